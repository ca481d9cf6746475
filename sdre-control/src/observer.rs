//! The SDRE state observer (docs/model.md §8, thesis 3.6 and 6.3).
//!
//! x̂̇ = f(x̂, u) + L (y − C x̂), L = P_o Cᵀ R_o⁻¹, with P_o the stabilizing solution of the dual
//! equation A P + P Aᵀ − P Cᵀ R_o⁻¹ C P + Q_o = 0 for the plant's own SDC with gravity at x̂.
//! f is the nominal model: the bare arm driven by the commanded torque, or the arm with rotors
//! driven by the quasi-static motor current (V − K_g N θ̇)/R_a of the saturated voltage.
//!
//! The measurements are samples: y_k is known at the communication point t_k only. Over
//! [t_k, t_k + h] the observer integrates the model plus a correction held constant, computed
//! from the innovation y_k − C x̂(t_k) (measurement and estimate at the same instant; holding
//! y_k against the moving x̂(t) instead would add a lag error of about h·θ̇/2). The correction is
//! the one the continuous correction term −L C e would make over h, spread evenly over the
//! step: Φ(h L C) L (y_k − C x̂_k) with Φ(Z) = (I − e^{−Z}) Z⁻¹ = ∫₀¹ e^{−sZ} ds. For h‖LC‖ ≪ 1
//! this is the thesis's continuous observer; for the very high gains of measured speeds (h‖LC‖
//! ≈ 10 at 1 ms with the docs/model.md weights) it stays stable, where holding L (y_k − C x̂_k)
//! itself would overshoot by a factor h‖LC‖ and diverge.
//!
//! The sampled-data design (docs/model.md §10) is a predictor–corrector instead: at t_k the
//! prediction x̂⁻_k is corrected with the sample, x̂_k = x̂⁻_k + L_d (y_k − C x̂⁻_k)
//! ([`SdreObserver::correct`]), so the command of t_k uses y_k; over the step the model
//! alone predicts x̂⁻_{k+1} from x̂_k with the held command ([`SdreObserver::predict`]). L_d is
//! the gain of the dual DARE of the pair (e^{A h}, C) with the weights Q_o h and R_o / h
//! ([`SdreObserver::update_gain_sampled`]).

use crate::riccati::{discrete, History, Matrix6, RiccatiError};
use crate::sampled::{exponential, rank_test_matrix};
use crate::sdc::{plant_sdc, spans_state_space, split, thesis_state, Vector6};
use arm_model::arm::ArmDynamics;
use arm_model::ode::{Dopri5, OdeError, Tolerance};
use arm_model::params::MotorParams;
use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

/// What drives the observer's model. (Held by value in the observer, whose size does not
/// matter; boxing would cost an allocation per FMU-state copy.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Drive {
    /// Ideal joint torques (the commanded τ).
    Torques,
    /// DC motors (the commanded, saturated V).
    Motors([MotorParams; 3]),
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObserverGain {
    /// L expanded to 6×6: L (y − x̂) with the unmeasured entries of the difference ignored.
    pub gain: Option<Matrix6>,
    pub history: History,
    /// The DARE sequence of the sampled design.
    pub sampled_history: discrete::History,
    pub fallbacks: u32,
    pub observable: bool,
}

impl ObserverGain {
    /// `*self = *source`, without copying the history's factorization when it is the same.
    pub fn assign_from(&mut self, source: &ObserverGain) {
        let ObserverGain {
            gain,
            history,
            sampled_history,
            fallbacks,
            observable,
        } = source;
        (self.gain, self.fallbacks, self.observable) = (*gain, *fallbacks, *observable);
        self.history.assign_from(history);
        self.sampled_history.assign_from(sampled_history);
    }
}

/// The estimate and its integrator's memory, advanced step by step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub x_hat: Vector6,
    integrator: Dopri5,
}

impl Estimate {
    pub fn new(x_hat: Vector6) -> Self {
        Estimate {
            x_hat,
            integrator: Dopri5::default(),
        }
    }
}

/// Tolerance of the observer's integration (its model is smooth; the innovation is held).
const TOLERANCE: Tolerance = Tolerance {
    rel: 1e-9,
    abs: 1e-9,
    max_steps: 1_000_000,
};

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObserverFailure {
    NotObservable,
    Riccati(RiccatiError),
}

/// The nominal model the observer (and, without it, the disturbance estimator) predicts with:
/// ẋ = f(x, u, d), the arm driven by the command u and a joint-torque disturbance d.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NominalModel {
    dynamics: ArmDynamics,
    drive: Drive,
}

impl NominalModel {
    pub fn new(dynamics: ArmDynamics, drive: Drive) -> Self {
        NominalModel { dynamics, drive }
    }

    /// f(x, u, d): u is the commanded torque or the saturated voltage, d a joint torque added
    /// to what u gives.
    pub fn rate(&self, x: &Vector6, u: &Vector3<f64>, d: &Vector3<f64>) -> Vector6 {
        let (q, qd) = split(x);
        let tau = match &self.drive {
            Drive::Torques => *u,
            Drive::Motors(m) => Vector3::from_fn(|k, _| {
                m[k].joint_torque((u[k] - m[k].k_g * m[k].n_gear * qd[k]) / m[k].r_a)
            }),
        } + d;
        let qdd = self
            .dynamics
            .acceleration(&q, &qd, &tau)
            .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        thesis_state(&qd, &qdd)
    }

    /// The estimate over [t, t + h] with `u`, `d` and `correction` (a rate) held.
    pub fn integrate(
        &self,
        est: &mut Estimate,
        u: &Vector3<f64>,
        d: &Vector3<f64>,
        correction: &Vector6,
        t: f64,
        h: f64,
    ) -> Result<(), OdeError> {
        let rhs = |_t: f64, x: &Vector6| self.rate(x, u, d) + correction;
        est.integrator
            .integrate(rhs, t, &mut est.x_hat, t + h, &TOLERANCE)
            .map(|_| ())
    }

    /// The mass matrix at the angles of `x`.
    pub fn mass_matrix(&self, x: &Vector6) -> Matrix3<f64> {
        self.dynamics.mass_matrix(&split(x).0)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdreObserver {
    dynamics: ArmDynamics,
    model: NominalModel,
    back_emf: Vector3<f64>,
    measured: [bool; 6],
    q_obs: Matrix6,
    /// Cᵀ R_o⁻¹ C.
    c_rinv_c: Matrix6,
}

impl SdreObserver {
    /// `measured`, `q_obs`, `r_obs` in thesis order (validated by the caller: a non-empty mask,
    /// Q_o ≥ 0, R_o > 0 on the measured states).
    pub fn new(
        dynamics: ArmDynamics,
        drive: Drive,
        measured: [bool; 6],
        q_obs: [f64; 6],
        r_obs: [f64; 6],
    ) -> Self {
        let back_emf = match &drive {
            Drive::Torques => Vector3::zeros(),
            Drive::Motors(m) => Vector3::from_fn(|k, _| m[k].back_emf_damping()),
        };
        let c_rinv_c = Matrix6::from_diagonal(&Vector6::from_fn(|i, _| {
            if measured[i] {
                1.0 / r_obs[i]
            } else {
                0.0
            }
        }));
        SdreObserver {
            dynamics,
            model: NominalModel::new(dynamics, drive),
            back_emf,
            measured,
            q_obs: Matrix6::from_diagonal(&q_obs.into()),
            c_rinv_c,
        }
    }

    /// The observer's A(x̂).
    pub fn sdc(&self, x_hat: &Vector6) -> Option<Matrix6> {
        let (q, qd) = split(x_hat);
        plant_sdc(&self.dynamics, &self.back_emf, &q, &qd)
    }

    /// Observability of (A(x̂), C), by the rank test on (Aᵀ, Cᵀ).
    pub fn observable_at(&self, x_hat: &Vector6) -> bool {
        self.sdc(x_hat).is_some_and(|a| self.observable_with(&a))
    }

    /// Observability of (A, C) for the observer's A.
    fn observable_with(&self, a: &Matrix6) -> bool {
        let mut ct = SMatrix::<f64, 6, 6>::zeros();
        let mut used = 0;
        for (i, _) in self.measured.iter().enumerate().filter(|(_, m)| **m) {
            ct[(i, used)] = 1.0;
            used += 1;
        }
        spans_state_space(&a.transpose(), &ct, used)
    }

    /// One gain update at x̂ with the same keep-last-gain rule as the controller.
    pub fn update_gain(
        &self,
        x_hat: &Vector6,
        state: &mut ObserverGain,
    ) -> Result<(), ObserverFailure> {
        self.update_gain_with(self.sdc(x_hat).as_ref(), state)
    }

    /// [`Self::update_gain`] with A(x̂) already formed ([`Self::sdc`]).
    pub fn update_gain_with(
        &self,
        a: Option<&Matrix6>,
        state: &mut ObserverGain,
    ) -> Result<(), ObserverFailure> {
        // A(x̂) once, for the rank test and the Riccati equation.
        let result = match a {
            Some(a) if self.observable_with(a) => state
                .history
                .solve(&a.transpose(), &self.c_rinv_c, &self.q_obs)
                .map(|sol| (sol.p, sol.p * self.c_rinv_c))
                .map_err(ObserverFailure::Riccati),
            _ => Err(ObserverFailure::NotObservable),
        };
        Self::record(result, state, |s, p| s.history.push(p))
    }

    /// One gain update of the sampled design for the step `h`: the pair (A_d, C) with
    /// A_d = e^{A(x̂) h}, observability checked on it, and the dual DARE
    /// P = A_d P (I + G P)⁻¹ A_dᵀ + Q_o h with G = Cᵀ (R_o / h)⁻¹ C. The correction gain, as the
    /// 6×6 L with zero columns for the unmeasured states, is
    /// L_d C = P Cᵀ (C P Cᵀ + R_o / h)⁻¹ C = (I + P G)⁻¹ P G.
    pub fn update_gain_sampled(
        &self,
        x_hat: &Vector6,
        state: &mut ObserverGain,
        h: f64,
    ) -> Result<(), ObserverFailure> {
        self.update_gain_sampled_with(self.sdc(x_hat).as_ref(), state, h)
    }

    /// [`Self::update_gain_sampled`] with A(x̂) already formed ([`Self::sdc`]).
    pub fn update_gain_sampled_with(
        &self,
        a: Option<&Matrix6>,
        state: &mut ObserverGain,
        h: f64,
    ) -> Result<(), ObserverFailure> {
        let g = self.c_rinv_c * h;
        let result = match a.map(|a| exponential(a, h)) {
            Some(a_d) if self.observable_with(&rank_test_matrix(&a_d, h)) => state
                .sampled_history
                .solve(&a_d.transpose(), &g, &(self.q_obs * h))
                .map_err(ObserverFailure::Riccati)
                .and_then(|sol| {
                    let pg = sol.p * g;
                    discrete::solve6(&(Matrix6::identity() + pg), &pg)
                        .map(|l| (sol.p, l))
                        .ok_or(ObserverFailure::Riccati(RiccatiError::Singular))
                }),
            _ => Err(ObserverFailure::NotObservable),
        };
        Self::record(result, state, |s, p| s.sampled_history.push(p))
    }

    /// Records an update's solution P and gain in `state`, or counts the fallback.
    fn record(
        result: Result<(Matrix6, Matrix6), ObserverFailure>,
        state: &mut ObserverGain,
        push: fn(&mut ObserverGain, Matrix6),
    ) -> Result<(), ObserverFailure> {
        match result {
            Ok((p, gain)) => {
                state.gain = Some(gain);
                push(state, p);
                state.observable = true;
                Ok(())
            }
            Err(e) => {
                state.fallbacks += 1;
                state.observable = e != ObserverFailure::NotObservable;
                Err(e)
            }
        }
    }

    /// The nominal model it predicts with.
    pub fn model(&self) -> &NominalModel {
        &self.model
    }

    /// The continuous design's correction of x̂ at the sample `y`, as the rate held over the step
    /// h: Φ(h L C) L (y − C x̂) (module documentation; zero before a first gain).
    pub fn correction_rate(
        &self,
        x_hat: &Vector6,
        y: &Vector6,
        gain: Option<&Matrix6>,
        h: f64,
    ) -> Vector6 {
        match gain {
            Some(l) => sampled_gain(l, h) * (y - x_hat),
            None => Vector6::zeros(),
        }
    }

    /// Advances x̂ over [t, t + h] with the input `u`, the disturbance estimate `d` and the
    /// measurement sample `y` (thesis order, unmeasured entries ignored) held: the continuous
    /// design's observer.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &self,
        est: &mut Estimate,
        u: &Vector3<f64>,
        d: &Vector3<f64>,
        y: &Vector6,
        gain: Option<&Matrix6>,
        t: f64,
        h: f64,
    ) -> Result<(), OdeError> {
        let correction = self.correction_rate(&est.x_hat, y, gain, h);
        self.model.integrate(est, u, d, &correction, t, h)
    }

    /// The sampled design's correction at a sample: x̂ = x̂⁻ + L_d (y − C x̂⁻), with `gain` the
    /// 6×6 L of [`Self::update_gain_sampled`] (no correction before a first gain).
    pub fn correct(&self, x_prior: &Vector6, y: &Vector6, gain: Option<&Matrix6>) -> Vector6 {
        match gain {
            Some(l) => x_prior + l * (y - x_prior),
            None => *x_prior,
        }
    }

    /// The sampled design's prediction: x̂ over [t, t + h] by the model alone, `u` and `d` held.
    pub fn predict(
        &self,
        est: &mut Estimate,
        u: &Vector3<f64>,
        d: &Vector3<f64>,
        t: f64,
        h: f64,
    ) -> Result<(), OdeError> {
        self.model.integrate(est, u, d, &Vector6::zeros(), t, h)
    }
}

/// Φ(h L) L with Φ(Z) = ∫₀¹ e^{−sZ} ds = Σ (−Z)ⁿ/(n+1)!. (L here is the expanded 6×6 gain, so
/// L C = L.) Only the k columns of the measured states are nonzero: with L = L_m S (L_m their
/// 6×k block, S the k×6 selection), Φ(h L_m S) L_m S = L_m Φ(h S L_m) S, since
/// (L_m S)ⁿ L_m = L_m (S L_m)ⁿ, so Φ is taken of the k×k matrix h S L_m (3×3 for positions
/// only) instead of the 6×6 h L. See [`phi`] for Φ itself.
pub fn sampled_gain(l: &Matrix6, h: f64) -> Matrix6 {
    let mut cols = [0; 6];
    let mut k = 0;
    for j in 0..6 {
        if l.column(j).iter().any(|x| *x != 0.0) {
            cols[k] = j;
            k += 1;
        }
    }
    match k {
        0 => Matrix6::zeros(),
        1 => reduced::<1>(l, h, &cols),
        2 => reduced::<2>(l, h, &cols),
        3 => reduced::<3>(l, h, &cols),
        4 => reduced::<4>(l, h, &cols),
        5 => reduced::<5>(l, h, &cols),
        _ => phi(&(l * h)) * l,
    }
}

/// L_m Φ(h S L_m) S for the K nonzero columns `cols` of L.
fn reduced<const K: usize>(l: &Matrix6, h: f64, cols: &[usize; 6]) -> Matrix6 {
    let l_m = SMatrix::<f64, 6, K>::from_fn(|i, c| l[(i, cols[c])]);
    let m = SMatrix::<f64, K, K>::from_fn(|r, c| l_m[(cols[r], c)]);
    let block = l_m * phi(&(m * h));
    let mut out = Matrix6::zeros();
    for (c, &col) in cols.iter().enumerate().take(K) {
        out.set_column(col, &block.column(c));
    }
    out
}

/// Φ(Z) = Σ (−Z)ⁿ/(n+1)! by scaling and squaring: Φ and e^{−Y} for Y = Z/2ˢ with ‖Y‖₁ ≤ 1/4
/// from a Taylor series of order 12 (truncation below 1e-17), then s doublings
/// Φ(2Y) = Φ(Y)(I + e^{−Y})/2, e^{−2Y} = (e^{−Y})². About three times cheaper than the
/// exponential of the block matrix [[−Z, I], [0, 0]], which the tests compare it with.
fn phi<const K: usize>(z: &SMatrix<f64, K, K>) -> SMatrix<f64, K, K> {
    let norm = z.lp_norm(1);
    let doublings = if norm > 0.25 {
        (norm / 0.25).log2().ceil() as i32
    } else {
        0
    };
    let y = z / 2f64.powi(doublings);
    let id = SMatrix::<f64, K, K>::identity();
    // Horner: Φ(Y) = I − Y/2! + Y²/3! − … = I − Y/2 (I − Y/3 (I − Y/4 (…))).
    let mut phi = id;
    for n in (2..=13).rev() {
        phi = id - y * phi / n as f64;
    }
    let mut e = id - y * phi;
    for _ in 0..doublings {
        phi = phi * (id + e) * 0.5;
        e = e * e;
    }
    phi
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_model::params::ArmParams;

    fn observer(measured: [bool; 6]) -> SdreObserver {
        SdreObserver::new(
            ArmDynamics::bare(&ArmParams::default()),
            Drive::Torques,
            measured,
            [1.0, 1e4, 1.0, 1e4, 1.0, 1e4],
            [1e-4; 6],
        )
    }

    #[test]
    fn sampled_gain_limits() {
        let l = Matrix6::from_diagonal(&Vector6::new(10.0, 1e4, 0.0, 1.0, 3.0, 5e3));
        let ld = sampled_gain(&l, 1e-3);
        for i in 0..6 {
            let z: f64 = 1e-3 * l[(i, i)];
            let exact = if z == 0.0 {
                0.0
            } else {
                (1.0 - (-z).exp()) / z * l[(i, i)]
            };
            assert!(
                (ld[(i, i)] - exact).abs() < 1e-9 * exact.abs().max(1.0),
                "{i}"
            );
        }
        // Small h: the continuous gain.
        let small = sampled_gain(&l, 1e-9);
        assert!((small - l).norm() < 1e-4 * l.norm());
        // A full, non-normal gain against the 12×12 block exponential.
        let full = Matrix6::from_fn(|i, j| {
            3e3 * (((3 * i + 5 * j) % 7) as f64 - 2.5) + if i == j { 9e3 } else { 0.0 }
        });
        // Φ(hL) L = [∫₀ʰ e^{−sL} ds] L / h, the top-right block of exp([[−hL, I], [0, 0]]).
        let matches_block_exponential = |l: &Matrix6| {
            let mut aug = SMatrix::<f64, 12, 12>::zeros();
            aug.fixed_view_mut::<6, 6>(0, 0).copy_from(&(-1e-3 * l));
            aug.fixed_view_mut::<6, 6>(0, 6)
                .copy_from(&Matrix6::identity());
            let reference = aug.exp().fixed_view::<6, 6>(0, 6).into_owned() * l;
            let got = sampled_gain(l, 1e-3);
            assert!(
                (got - reference).norm() < 1e-10 * reference.norm(),
                "{}",
                (got - reference).norm() / reference.norm()
            );
            got
        };
        matches_block_exponential(&full);
        // Positions measured only: three nonzero columns, the reduced 3×3 path.
        let mut positions = full;
        for j in [1, 3, 5] {
            positions.set_column(j, &Vector6::zeros());
        }
        let got = matches_block_exponential(&positions);
        for j in [1, 3, 5] {
            assert_eq!(got.column(j), Vector6::zeros().column(0));
        }
    }

    #[test]
    fn the_thesis_masks_are_observable() {
        let x = Vector6::new(0.1, 0.05, 0.1, 0.05, 0.1, 0.05);
        for mask in [
            [true, false, true, false, true, false],
            [true, false, true, true, true, true],
            [true, true, true, false, true, true],
            [true, false, true, false, true, true],
        ] {
            let o = observer(mask);
            assert!(o.observable_at(&x), "{mask:?}");
            let mut g = ObserverGain::default();
            o.update_gain(&x, &mut g).unwrap();
            assert!(g.gain.is_some() && g.observable);
        }
    }

    #[test]
    fn the_estimate_converges_on_the_true_free_motion() {
        // Torque-free arm: the observer, fed exact position samples every 1 ms, converges.
        let o = observer([true, false, true, false, true, false]);
        let d = ArmDynamics::bare(&ArmParams::default());
        let tol = Tolerance {
            rel: 1e-10,
            abs: 1e-10,
            max_steps: 100_000,
        };
        let mut x = thesis_state(&Vector3::new(0.3, -0.2, 0.4), &Vector3::zeros());
        let mut est = Estimate::new(Vector6::zeros());
        let mut int_plant = Dopri5::default();
        let mut g = ObserverGain::default();
        let h = 1e-3;
        for k in 0..400 {
            let t = k as f64 * h;
            o.update_gain(&est.x_hat, &mut g).unwrap();
            o.advance(
                &mut est,
                &Vector3::zeros(),
                &Vector3::zeros(),
                &x,
                g.gain.as_ref(),
                t,
                h,
            )
            .unwrap();
            let f = |_t: f64, s: &Vector6| {
                let (q, qd) = split(s);
                thesis_state(&qd, &d.acceleration(&q, &qd, &Vector3::zeros()).unwrap())
            };
            int_plant.integrate(f, t, &mut x, t + h, &tol).unwrap();
        }
        let err = (x - est.x_hat).norm();
        assert!(err < 1e-6, "estimation error {err}");
    }
}
