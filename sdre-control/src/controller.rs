//! The SDRE tracking controller (docs/model.md §7, thesis 3.3–3.5).
//!
//! Law: τ = M(q) q̈_ref + C(q, q̇) q̇_ref + D q̇_ref + G(q) + v, v = −R⁻¹ Bᵀ P e, e = x − x_ref,
//! with P the stabilizing solution of the CARE of the exact error SDC
//! ė = A(x) e + B(x) v, A = [[0, I], [0, −M⁻¹(C + D)]], B = [[0], [M⁻¹]]. The nominal model is
//! the bare arm when driving torques and includes the rotors' reflected inertia and friction
//! when driving motors. Voltage output inverts the motor quasi-statically:
//! i* = τ / (N K_m), V = R_a i* + K_g N q̇, saturated at ±V_max (the L_a di*/dt term is left out:
//! L_a/R_a = 0.74 ms is below the 1 ms communication step).
//!
//! That is the thesis's continuous-time design ([`Design::Continuous`]). The sampled-data design
//! ([`Design::Sampled`], docs/model.md §10) designs for the command held over the step h: the
//! zero-order-hold pair (A_d, B_d) of the same error SDC ([`crate::sampled`]), the weights Q h
//! and R h, the DARE P = A_dᵀ P (I + G P)⁻¹ A_d + Q h with G = B_d (R h)⁻¹ B_dᵀ, and
//! K_d = (R h + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d. In motor mode it keeps the back-EMF damping
//! D_emf = N² K_m K_g / R_a of the held voltage in the error's plant instead of cancelling it
//! with the speed of the point: τ = … + D_emf (q̇_ref − q̇) + v, so that the voltage
//! V = R_a τ/(N K_m) + K_g N q̇ = R_a (M q̈_ref + (C + D + D_emf) q̇_ref + G + v)/(N K_m) depends
//! on q̇ only through C and the gain, which the discretized model accounts for over the step.

use crate::riccati::{discrete, History, Matrix6, RiccatiError};
use crate::sampled::{pair_from_blocks, rank_test_matrix};
use crate::sdc::{
    assemble, on_speeds, spans_state_space, split, tracking_error_blocks, Gain, SdcBlocks, Vector6,
};
use crate::trajectory::Reference;
use arm_model::arm::ArmDynamics;
use arm_model::params::MotorParams;
use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};

/// What the last gain updates found; stored in FMU states.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GainState {
    /// The gain in use (None before the first successful update: feed-forward only).
    pub gain: Option<Gain>,
    /// The last good Riccati solutions (warm starts of the next update).
    pub history: History,
    /// The same for the sampled design's DARE.
    pub sampled_history: discrete::History,
    /// Updates that kept the previous gain.
    pub fallbacks: u32,
    /// Result of the last controllability check.
    pub controllable: bool,
    /// Relative residual of the last successful solve.
    pub residual: f64,
}

impl GainState {
    /// `*self = *source`, without copying the history's factorization when it is the same.
    pub fn assign_from(&mut self, source: &GainState) {
        let GainState {
            gain,
            history,
            sampled_history,
            fallbacks,
            controllable,
            residual,
        } = source;
        (self.gain, self.fallbacks, self.controllable, self.residual) =
            (*gain, *fallbacks, *controllable, *residual);
        self.history.assign_from(history);
        self.sampled_history.assign_from(sampled_history);
    }
}

/// Why an update kept the previous gain.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GainFailure {
    /// The rank test failed (thesis step 2).
    NotControllable,
    /// The Riccati solve failed.
    Riccati(RiccatiError),
}

/// How the gains are designed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Design {
    /// For the command held over the communication step (docs/model.md §10).
    Sampled,
    /// The thesis's continuous-time design (docs/model.md §7).
    Continuous,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdreController {
    dynamics: ArmDynamics,
    q: Matrix6,
    r: Vector3<f64>,
    r_inv: Vector3<f64>,
    design: Design,
    /// D_emf's diagonal when the sampled design drives motors (module documentation).
    back_emf: Option<Vector3<f64>>,
}

impl SdreController {
    /// `q_diag` in thesis order, `r_diag` per joint (validated by the caller: Q ≥ 0, R > 0);
    /// `motors` when the command is a voltage.
    pub fn new(
        dynamics: ArmDynamics,
        q_diag: [f64; 6],
        r_diag: [f64; 3],
        design: Design,
        motors: Option<&[MotorParams; 3]>,
    ) -> Self {
        let back_emf = match (design, motors) {
            (Design::Sampled, Some(m)) => Some(Vector3::from_fn(|k, _| m[k].back_emf_damping())),
            _ => None,
        };
        SdreController {
            dynamics,
            q: Matrix6::from_diagonal(&q_diag.into()),
            r: r_diag.into(),
            r_inv: Vector3::from_fn(|k, _| 1.0 / r_diag[k]),
            design,
            back_emf,
        }
    }

    pub fn dynamics(&self) -> &ArmDynamics {
        &self.dynamics
    }

    pub fn design(&self) -> Design {
        self.design
    }

    /// One gain update at the state `x` (thesis steps 2–8): controllability check, Riccati
    /// solve warm-started from the last solution, the gain. `h` is the step the sampled design
    /// holds the command for (the continuous design ignores it). On failure the previous gain
    /// is kept and counted.
    pub fn update_gain(
        &self,
        x: &Vector6,
        state: &mut GainState,
        h: f64,
    ) -> Result<(), GainFailure> {
        self.update_gain_with(self.sdc_blocks(x).as_ref(), state, h)
    }

    /// [`Self::update_gain`] with the SDC's blocks at the state already formed
    /// ([`Self::sdc_blocks`]; None where M(q) is singular).
    pub fn update_gain_with(
        &self,
        blocks: Option<&SdcBlocks>,
        state: &mut GainState,
        h: f64,
    ) -> Result<(), GainFailure> {
        let result = match (blocks, self.design) {
            (None, _) => Err(GainFailure::Riccati(RiccatiError::NonFinite)),
            (Some(blocks), Design::Continuous) => {
                self.try_gain(blocks, &mut state.history)
                    .map(|(gain, p, residual)| {
                        state.history.push(p);
                        (gain, residual)
                    })
            }
            (Some(blocks), Design::Sampled) => self
                .try_sampled_gain(blocks, h, &mut state.sampled_history)
                .map(|(gain, p, residual)| {
                    state.sampled_history.push(p);
                    (gain, residual)
                }),
        };
        match result {
            Ok((gain, residual)) => {
                state.gain = Some(gain);
                state.residual = residual;
                state.controllable = true;
                Ok(())
            }
            Err(e) => {
                state.fallbacks += 1;
                state.controllable = e != GainFailure::NotControllable;
                Err(e)
            }
        }
    }

    /// The relative Riccati residual of the kept solution (the last update's P) under the pair
    /// of the SDC `blocks` for the step `h`: how far the kept gain is from this point's optimum
    /// as the residual measures it (infinite without a kept solution). The alternative measure
    /// of the gain policy ([`crate::gain_policy::GainMeasure::Residual`], docs/model.md §16).
    pub fn kept_residual(&self, blocks: &SdcBlocks, state: &GainState, h: f64) -> f64 {
        match self.design {
            Design::Continuous => state.history.last().map(|p| {
                let (a, _, g) = self.continuous_pair(blocks);
                crate::riccati::continuous::residual(&a, &g, &self.q, p)
            }),
            Design::Sampled => state.sampled_history.last().map(|p| {
                let (a_d, _, g) = self.sampled_pair(blocks, h);
                discrete::residual(&a_d, &g, &(self.q * h), p)
            }),
        }
        .unwrap_or(f64::INFINITY)
    }

    /// The continuous design's A, B and G = B R⁻¹ Bᵀ of the SDC `blocks`.
    fn continuous_pair(&self, (vel, m_inv): &SdcBlocks) -> (Matrix6, Matrix6, Matrix6) {
        let a = assemble(&Matrix3::zeros(), vel);
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                b[(2 * i + 1, j)] = m_inv[(i, j)];
            }
        }
        let g = on_speeds(&(m_inv * Matrix3::from_diagonal(&self.r_inv) * m_inv));
        (a, b, g)
    }

    /// The sampled design's A_d, B_d and G = B_d (R h)⁻¹ B_dᵀ of the SDC `blocks` for the step h.
    fn sampled_pair(
        &self,
        (vel, m_inv): &SdcBlocks,
        h: f64,
    ) -> (Matrix6, SMatrix<f64, 6, 3>, Matrix6) {
        let (a_d, b_d) = pair_from_blocks(vel, m_inv, h);
        let r_d = self.r * h;
        let g = b_d * Matrix3::from_diagonal(&r_d.map(|r| 1.0 / r)) * b_d.transpose();
        (a_d, b_d, g)
    }

    fn try_gain(
        &self,
        blocks: &SdcBlocks,
        history: &mut History,
    ) -> Result<(Gain, Matrix6, f64), GainFailure> {
        let m_inv = blocks.1;
        let (a, b, g) = self.continuous_pair(blocks);
        if !spans_state_space(&a, &b, 3) {
            return Err(GainFailure::NotControllable);
        }
        let sol = history
            .solve(&a, &g, &self.q)
            .map_err(GainFailure::Riccati)?;
        // K = R⁻¹ Bᵀ P: row j of Bᵀ P is Σ_i M⁻¹_ij P[2i+1, :].
        let gain = Gain::from_fn(|j, c| {
            self.r_inv[j]
                * (0..3)
                    .map(|i| m_inv[(i, j)] * sol.p[(2 * i + 1, c)])
                    .sum::<f64>()
        });
        Ok((gain, sol.p, sol.residual))
    }

    /// The sampled design's gain for the step `h` (module documentation).
    fn try_sampled_gain(
        &self,
        blocks: &SdcBlocks,
        h: f64,
        history: &mut discrete::History,
    ) -> Result<(Gain, Matrix6, f64), GainFailure> {
        let (a_d, b_d, g) = self.sampled_pair(blocks, h);
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        b.fixed_columns_mut::<3>(0).copy_from(&b_d);
        if !spans_state_space(&rank_test_matrix(&a_d, h), &b, 3) {
            return Err(GainFailure::NotControllable);
        }
        let r_d = self.r * h;
        let sol = history
            .solve(&a_d, &g, &(self.q * h))
            .map_err(GainFailure::Riccati)?;
        let bt_p = b_d.transpose() * sol.p;
        let gain = (Matrix3::from_diagonal(&r_d) + bt_p * b_d)
            .cholesky()
            .ok_or(GainFailure::Riccati(RiccatiError::Singular))?
            .solve(&(bt_p * a_d));
        Ok((gain, sol.p, sol.residual))
    }

    /// The closed loop A − B K that the gain `k` gives on the design's continuous-time
    /// tracking-error SDC with the `blocks` of [`Self::sdc_blocks`]: what the gain policy
    /// compares (docs/model.md §16).
    pub fn closed_loop(&self, (vel, m_inv): &SdcBlocks, k: &Gain) -> Matrix6 {
        let mut f = assemble(&Matrix3::zeros(), vel);
        let b_k = m_inv * k;
        for i in 0..3 {
            for c in 0..6 {
                f[(2 * i + 1, c)] -= b_k[(i, c)];
            }
        }
        f
    }

    /// The blocks of the design's tracking-error SDC at `x` (V = −M⁻¹(C + D + D_emf), with the
    /// sampled design's back-EMF damping, and M⁻¹): what a gain update and the gain policy
    /// start from. None where M(q) is singular.
    pub fn sdc_blocks(&self, x: &Vector6) -> Option<SdcBlocks> {
        let (q, qd) = split(x);
        tracking_error_blocks(&self.dynamics, self.back_emf.as_ref(), &q, &qd)
    }

    /// The joint torques for state `x`, the reference `r` at the point, `feedforward` the
    /// reference its feed-forward term uses (the point's, or the mean over the held step), the
    /// gain in use and the estimated disturbance torque `d_hat` (subtracted; docs/model.md §12).
    pub fn torque(
        &self,
        x: &Vector6,
        r: &Reference,
        feedforward: &Reference,
        gain: Option<&Gain>,
        d_hat: Option<&Vector3<f64>>,
    ) -> Vector3<f64> {
        let (q, qd) = split(x);
        let d = &self.dynamics;
        let link = d.data(&q);
        let mut tau = d.mass_matrix_at(&link) * feedforward.qdd
            + (d.coriolis_matrix_at(&link, &qd) + d.damping_matrix()) * feedforward.qd
            + d.gravity_at(&link);
        if let Some(emf) = &self.back_emf {
            tau += emf.component_mul(&(feedforward.qd - qd));
        }
        if let Some(k) = gain {
            tau -= k * (x - crate::sdc::thesis_state(&r.q, &r.qd));
        }
        if let Some(d) = d_hat {
            tau -= d;
        }
        tau
    }
}

/// Motor voltages that deliver `tau` at joint speeds `qd`: V = R_a τ/(N K_m) + K_g N q̇,
/// saturated at ±V_max.
pub fn voltage(motors: &[MotorParams; 3], tau: &Vector3<f64>, qd: &Vector3<f64>) -> Vector3<f64> {
    Vector3::from_fn(|k, _| {
        let m = &motors[k];
        m.saturate(m.r_a * tau[k] / (m.n_gear * m.k_m) + m.k_g * m.n_gear * qd[k])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampled::tracking_error_pair;
    use crate::sdc::thesis_state;
    use arm_model::params::ArmParams;

    const TABLE5_Q: [f64; 6] = [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0];

    #[test]
    fn the_kept_solution_s_residual_grows_as_the_state_moves_from_its_update() {
        let d = ArmDynamics::bare(&ArmParams::default());
        for design in [Design::Continuous, Design::Sampled] {
            let c = SdreController::new(d, TABLE5_Q, [0.05; 3], design, None);
            let x = thesis_state(&Vector3::new(0.5, 0.2, -0.1), &Vector3::new(0.1, 0.0, 0.2));
            let blocks = |x: &Vector6| c.sdc_blocks(x).unwrap();
            let mut s = GainState::default();
            assert_eq!(
                c.kept_residual(&blocks(&x), &s, 1e-3),
                f64::INFINITY,
                "nothing kept"
            );
            c.update_gain(&x, &mut s, 1e-3).unwrap();
            let at_update = c.kept_residual(&blocks(&x), &s, 1e-3);
            assert!(
                at_update < 1e-10,
                "{design:?}: {at_update:e} where it was solved"
            );
            let near = c.kept_residual(&blocks(&(x + Vector6::repeat(1e-4))), &s, 1e-3);
            let far = c.kept_residual(&blocks(&(x + Vector6::repeat(1e-1))), &s, 1e-3);
            assert!(
                at_update < near && near < far,
                "{design:?}: {at_update:e} {near:e} {far:e}"
            );
        }
    }

    #[test]
    fn at_rest_on_the_reference_the_torque_is_gravity() {
        let d = ArmDynamics::bare(&ArmParams::default());
        for design in [Design::Continuous, Design::Sampled] {
            let c = SdreController::new(d, TABLE5_Q, [0.05; 3], design, None);
            let q = Vector3::new(0.5, 0.2, -0.1);
            let x = thesis_state(&q, &Vector3::zeros());
            let mut s = GainState::default();
            c.update_gain(&x, &mut s, 1e-3).unwrap();
            let r = Reference {
                q,
                qd: Vector3::zeros(),
                qdd: Vector3::zeros(),
            };
            let tau = c.torque(&x, &r, &r, s.gain.as_ref(), None);
            assert!((tau - d.gravity(&q)).norm() < 1e-12, "{design:?}");
            assert!(s.residual < 1e-10 && s.controllable);
            // A warm second update at a nearby state reuses P.
            let x2 = x + Vector6::repeat(1e-3);
            c.update_gain(&x2, &mut s, 1e-3).unwrap();
            assert_eq!(s.fallbacks, 0);
        }
    }

    /// The gain of one update of `design` at `x` for the step `h`.
    fn gain_at(c: &SdreController, x: &Vector6, h: f64) -> Gain {
        let mut s = GainState::default();
        c.update_gain(x, &mut s, h).unwrap();
        s.gain.unwrap()
    }

    #[test]
    fn the_sampled_gain_tends_to_the_continuous_one_and_stabilizes_the_hold() {
        let params = arm_model::params::PlantParams::default();
        let x = thesis_state(&Vector3::new(0.3, -0.4, 0.6), &Vector3::new(0.5, -0.2, 0.8));
        // Motor mode without its back-EMF term (so the two designs share the plant): as
        // h → 0 the DARE of (A_d, B_d, Q h, R h) tends to the CARE.
        let d = ArmDynamics::with_motors(&params.arm, &params.motors);
        let continuous = SdreController::new(d, TABLE5_Q, [0.05; 3], Design::Continuous, None);
        let sampled = SdreController::new(d, TABLE5_Q, [0.05; 3], Design::Sampled, None);
        let k_c = gain_at(&continuous, &x, 1e-3);
        let k_d = gain_at(&sampled, &x, 1e-7);
        let diff = (k_d - k_c).norm() / k_c.norm();
        assert!(diff < 1e-3, "h = 1e-7: {diff:e}");
        // Torque mode at 10 ms: the continuous gain destabilizes the held loop, the sampled
        // one makes its closed loop A_d − B_d K_d Schur stable.
        let bare = ArmDynamics::bare(&params.arm);
        let h = 1e-2;
        let (q, qd) = split(&x);
        let (a_d, b_d) = tracking_error_pair(&bare, None, &q, &qd, h).unwrap();
        let radius = |k: &Gain| {
            (a_d - b_d * k)
                .complex_eigenvalues()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max)
        };
        let continuous = SdreController::new(bare, TABLE5_Q, [0.05; 3], Design::Continuous, None);
        let sampled = SdreController::new(bare, TABLE5_Q, [0.05; 3], Design::Sampled, None);
        let (rho_c, rho_d) = (
            radius(&gain_at(&continuous, &x, h)),
            radius(&gain_at(&sampled, &x, h)),
        );
        assert!(rho_c > 1.0 && rho_d < 1.0, "{rho_c} {rho_d}");
    }

    #[test]
    fn the_sampled_motor_law_keeps_the_back_emf_in_the_plant() {
        // V = R_a τ/(N K_m) + K_g N q̇ with τ = … + D_emf (q̇_ref − q̇): the voltage depends on
        // the speed of the point only through C(q, q̇) and the feedback.
        let params = arm_model::params::PlantParams::default();
        let d = ArmDynamics::with_motors(&params.arm, &params.motors);
        let c = SdreController::new(
            d,
            TABLE5_Q,
            [0.05; 3],
            Design::Sampled,
            Some(&params.motors),
        );
        let q = Vector3::new(0.2, 0.1, 0.3);
        let r = Reference {
            q,
            qd: Vector3::new(0.4, -0.3, 0.2),
            qdd: Vector3::zeros(),
        };
        let emf = params.motors[0].back_emf_damping();
        let qd = Vector3::new(0.1, 0.2, -0.5);
        let x = thesis_state(&q, &qd);
        let tau = c.torque(&x, &r, &r, None, None);
        let link = d.data(&q);
        let want = d.mass_matrix_at(&link) * r.qdd
            + (d.coriolis_matrix_at(&link, &qd) + d.damping_matrix()) * r.qd
            + d.gravity_at(&link)
            + (r.qd - qd) * emf;
        assert!((tau - want).norm() < 1e-12);
    }

    #[test]
    fn voltage_inverts_the_motor_and_saturates() {
        let m = [MotorParams::default(); 3];
        let tau = Vector3::new(0.5, -0.2, 5.0);
        let qd = Vector3::new(1.0, 0.0, 0.0);
        let v = voltage(&m, &tau, &qd);
        let i = (v[0] - m[0].k_g * m[0].n_gear * qd[0]) / m[0].r_a;
        assert!((m[0].joint_torque(i) - tau[0]).abs() < 1e-12);
        assert_eq!(v[2], 12.0);
    }
}
