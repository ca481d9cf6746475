//! The plant's integrator in motor mode (docs/model.md §15): Dormand–Prince 5(4) on the state
//! minus the armature circuit's fast transient, which is subtracted in closed form.
//!
//! Every held voltage restarts the current's transient, rate ≈ R_a/L_a ≈ 1350 /s, and the mechanics
//! see it through N K_m i. DP5 must resolve that exponential for accuracy (not stability): about
//! 34 right-hand sides per 1 ms step at rel_tol 1e-9. Here, at the start of each call, the linear
//! part of the (θ̇, i) dynamics is frozen, its fast invariant subspace found (Chang's block
//! diagonalisation, a fixed-point iteration contracting by about 3 % a sweep) and the state's
//! component along it taken out as z(t) = exact solution of the frozen fast mode, in i, θ̇ and θ.
//! DP5, unchanged (its error control, its step-size memory), integrates y = x − z, whose
//! right-hand side f(y + z) − ż is smooth; x = y + z at the end. z is only a change of variables:
//! if the frozen model were poor, DP5 would take smaller steps, never return a less accurate x.
//! Hand-written for the reasons of `ode.rs` (no allocation, serializable memory), in 3×3 blocks.

use crate::ode::{Dopri5, OdeError, Stats, Tolerance};
use crate::plant::{self, Actuation, KnownRate, Plant, PlantState};
use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::{Deserialize, Serialize};
use std::cell::Cell;

/// The plant's integrator (`integrator` of docs/interface.md): the transient-split DP5, the
/// default, or plain DP5. In torque mode (no currents) both are plain DP5.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum PlantIntegrator {
    /// DP5 on x − z, z the armature's fast transient (docs/model.md §15), and the last call's
    /// block-diagonalisation (P, Q), the next call's starting point.
    Split(Dopri5, Option<(Matrix3<f64>, Matrix3<f64>)>),
    /// Dormand–Prince 5(4) on x.
    DormandPrince(Dopri5),
}

impl PlantIntegrator {
    /// The default: the transient-split DP5.
    pub fn split() -> Self {
        PlantIntegrator::Split(Dopri5::default(), None)
    }

    /// Plain Dormand–Prince 5(4).
    pub fn dormand_prince() -> Self {
        PlantIntegrator::DormandPrince(Dopri5::default())
    }

    /// Integrates the plant under the held `input` from `t0` to `t_end`; on error `x` holds the
    /// state at the reported time. `known`: ẋ at the start where the caller kept it from the
    /// last call (`&mut None` if it keeps none), left holding ẋ at the state reached (None if
    /// the last evaluation was elsewhere): two right-hand sides a step fewer for a caller that
    /// keeps it (the ArmPlant FMU, its outputs included), with the same result.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate(
        &mut self,
        plant: &Plant,
        input: &Vector3<f64>,
        t0: f64,
        x: &mut PlantState,
        t_end: f64,
        tol: &Tolerance,
        known: &mut Option<KnownRate>,
    ) -> Result<Stats, OdeError> {
        // The last evaluation (two plain cells: an Option of the pair was a memcpy call at
        // every right-hand side).
        let (last_x, last_dx, evaluated) = (Cell::new(*x), Cell::new(*x), Cell::new(false));
        let rhs = |x: &PlantState| {
            let dx = plant.derivative(x, input);
            last_x.set(*x);
            last_dx.set(dx);
            evaluated.set(true);
            dx
        };
        let start = known.and_then(|k| k.derivative(plant, x, input));
        let dx0 = start.unwrap_or_else(|| rhs(x));
        let result = self.integrate_with(plant, rhs, t0, x, dx0, t_end, tol);
        if evaluated.get() {
            *known = (last_x.get() == *x).then(|| KnownRate::new(plant, x, input, &last_dx.get()));
        }
        result
    }

    /// As [`PlantIntegrator::integrate`] with the right-hand side given and its value `dx0` at
    /// `x` (`rhs` must be the plant's derivative at a held input; a test counts its evaluations).
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_with<F>(
        &mut self,
        plant: &Plant,
        rhs: F,
        t0: f64,
        x: &mut PlantState,
        dx0: PlantState,
        t_end: f64,
        tol: &Tolerance,
    ) -> Result<Stats, OdeError>
    where
        F: Fn(&PlantState) -> PlantState,
    {
        match self {
            PlantIntegrator::DormandPrince(dp) => {
                dp.integrate_from(|_, x| rhs(x), t0, x, dx0, t_end, tol)
            }
            PlantIntegrator::Split(dp, last) => {
                let mode = match plant.actuation() {
                    Actuation::Motors => {
                        FastMode::new(plant, x, &dx0, &rhs, last.as_ref(), t_end - t0, tol.rel)
                    }
                    Actuation::Torques => None,
                };
                *last = mode.as_ref().map(|m| (m.p, m.q));
                let Some(mode) = mode else {
                    return dp.integrate_from(|_, x| rhs(x), t0, x, dx0, t_end, tol);
                };
                let (z0, dz0) = mode.at(0.0);
                let mut y = *x - z0;
                let g = |t: f64, y: &PlantState| {
                    let (z, dz) = mode.at(t - t0);
                    rhs(&(y + z)) - dz
                };
                let result = dp.integrate_from(g, t0, &mut y, dx0 - dz0, t_end, tol);
                let reached = result.as_ref().map_or_else(|e| e.reached(), |_| t_end);
                *x = y + mode.at(reached - t0).0;
                result
            }
        }
    }
}

/// Sweeps of the block-diagonalisation's fixed-point iterations at most.
const MAX_SWEEPS: usize = 60;

/// The frozen fast mode of one call. With A the Jacobian of (θ̈, di/dt) in (θ̇, i) at the call's
/// start (A₁₁ = −M⁻¹ ∂(Cθ̇ + Dθ̇)/∂θ̇, A₁₂ = M⁻¹ N K_m, A₂₁ = −K_g N/L_a, A₂₂ = −R_a/L_a), η = i + Pθ̇
/// obeys η̇ = Fη + (slow forcing), F = A₂₂ + P A₁₂, and the fast subspace is θ̇ = Qη,
/// i = (I − PQ)η. The transient is w(τ) = e^{τF} w₀, w₀ = F⁻²η̈(0) (η less its slow part).
#[derive(Clone, Copy, Debug)]
struct FastMode {
    /// F = −λ̄ I + E, λ̄ the mean of R_a/L_a.
    shift: f64,
    e: Matrix3<f64>,
    e_norm: f64,
    w0: Vector3<f64>,
    /// Eᵏ w₀ / k!: e^{τE} w₀ = Σ τᵏ (Eᵏ w₀ / k!) for τ ≤ `series_reach` (within the call's
    /// span and ‖τE‖ ≤ ½), computed once a call (the terms that reach needs) instead of a matrix
    /// product a term at every stage.
    series: [Vector3<f64>; MAX_TERMS],
    series_reach: f64,
    /// Beyond this τ the mode is below 1e-30 A and taken as zero.
    vanishes_after: f64,
    /// The block-diagonalisation's P (η = i + Pθ̇).
    p: Matrix3<f64>,
    /// Q (θ̇ of the mode).
    q: Matrix3<f64>,
    /// w ↦ the mode's θ (Q F⁻¹ w, integrated from w₀), θ̇ (Q w), i ((I − PQ) w), θ̈ (Q F w) and
    /// di/dt ((I − PQ) F w), stacked.
    maps: SMatrix<f64, 15, 3>,
    /// Q F⁻¹ w₀, the θ of the mode at τ = 0.
    theta_offset: Vector3<f64>,
}

/// Terms of the transient's Taylor series at most: ‖τE‖ ≤ ½ wherever it is summed, which
/// [`terms`] gives 16 for 1e-17 (a test checks it). No more: the mode is built at every step and
/// its series array copied with it.
const MAX_TERMS: usize = 16;

/// The number of terms of e^{hE}'s Taylor series whose remainder bound xⁿ/n! is below 1e-17,
/// x = ‖hE‖ ≤ ½.
fn terms(x: f64) -> usize {
    let (mut order, mut bound) = (1, x);
    while order < MAX_TERMS && bound > 1e-17 {
        order += 1;
        bound *= x / order as f64;
    }
    order
}

/// P and Q are found to the relative accuracy asked of the integration (within [1e-15, 1e-6]):
/// an error in them only leaves that fraction of the transient in y, for DP5 to resolve, never
/// an error in x (docs/model.md §15).
fn converged(new: &Matrix3<f64>, old: &Matrix3<f64>, rel_tol: f64) -> bool {
    // One pass (nalgebra's `amax` twice cost 4 % of the default loop). What is not finite
    // never converges.
    let (mut change, mut size) = (0.0f64, 0.0f64);
    for (n, o) in new.iter().zip(old.iter()) {
        if !(n.is_finite() && o.is_finite()) {
            return false;
        }
        change = change.max((n - o).abs());
        size = size.max(n.abs());
    }
    change <= rel_tol.clamp(1e-15, 1e-6) * size
}

impl FastMode {
    /// The mode for a call of `span` seconds; None if the frozen model is unusable (then plain
    /// DP5 integrates).
    fn new<F: Fn(&PlantState) -> PlantState>(
        plant: &Plant,
        x: &PlantState,
        dx: &PlantState,
        rhs: &F,
        warm: Option<&(Matrix3<f64>, Matrix3<f64>)>,
        span: f64,
        rel_tol: f64,
    ) -> Option<Self> {
        let motors = &plant.params().motors;
        let (theta, omega) = (plant::theta(x), plant::omega(x));
        let link = plant.dynamics().data(&theta);
        let m_inv = plant.dynamics().mass_factor_at(&link)?.inverse();
        let a11 = -m_inv * plant.dynamics().speed_jacobian_at(&link, &omega);
        let a12 =
            m_inv * Matrix3::from_diagonal(&Vector3::from_fn(|k, _| motors[k].joint_torque(1.0)));
        let lam = Vector3::from_fn(|k, _| motors[k].r_a / motors[k].l_a);
        let gam = Vector3::from_fn(|k, _| motors[k].k_g * motors[k].n_gear / motors[k].l_a);
        // P = A₂₂⁻¹ (A₂₁ + P A₁₁ − P A₁₂ P).
        // From the last call's P and Q (the state moved little), else from the uncoupled P.
        let mut p = warm.map_or_else(|| Matrix3::from_diagonal(&gam.component_div(&lam)), |w| w.0);
        let mut done = false;
        for _ in 0..MAX_SWEEPS {
            let r = Matrix3::from_diagonal(&gam) - p * a11 + p * a12 * p;
            let next = Matrix3::from_fn(|i, j| r[(i, j)] / lam[i]);
            done = converged(&next, &p, rel_tol);
            p = next;
            if done {
                break;
            }
        }
        let f = Matrix3::from_diagonal(&(-lam)) + p * a12;
        let f_inv = f.try_inverse()?;
        // Q F = A₁₂ + (A₁₁ − A₁₂ P) Q.
        let s = a11 - a12 * p;
        let mut q = warm.map_or_else(|| a12 * f_inv, |w| w.1);
        let mut done_q = false;
        for _ in 0..MAX_SWEEPS {
            let next = (a12 + s * q) * f_inv;
            done_q = converged(&next, &q, rel_tol);
            q = next;
            if done_q {
                break;
            }
        }
        let shift = lam.mean();
        let e = f + Matrix3::from_diagonal_element(shift);
        let e_norm = (0..3).map(|i| e.row(i).abs().sum()).fold(0.0, f64::max);
        // The mode must decay: else the frozen model is no help.
        if !(done && done_q && e_norm < 0.9 * shift) {
            return None;
        }
        // The transient's amplitude: η less its slow part −F⁻¹g − F⁻²ġ − … (g the slow forcing of
        // η̇ = Fη + g), which is F⁻²η̈ to second order. η̈ from ẍ by a forward difference along ẋ
        // (one right-hand side; its error of ~1e-7 relative only leaves a remainder DP5 resolves).
        let d = 1e-7 * x.amax().max(1.0) / dx.amax().max(1e-300);
        let ddx = (rhs(&(x + dx * d)) - dx) / d;
        let eta_ddot = plant::current(&ddx) + p * plant::omega(&ddx);
        let w0 = f_inv * (f_inv * eta_ddot);
        // The bound |w₀| e^{(‖E‖ − λ̄)τ} is below 1e-30 A beyond this τ.
        let vanishes_after = (1e-30 / w0.amax().max(1e-300)).ln() / (e_norm - shift);
        let mut series = [Vector3::zeros(); MAX_TERMS];
        series[0] = w0;
        let series_reach = span.min(vanishes_after).min(0.5 / e_norm.max(1e-300));
        for k in 1..terms(e_norm * series_reach) {
            series[k] = e * series[k - 1] / k as f64;
        }
        let (q_f_inv, i_map) = (q * f_inv, Matrix3::identity() - p * q);
        let mut maps = SMatrix::<f64, 15, 3>::zeros();
        for (k, block) in [q_f_inv, q, i_map, q * f, i_map * f].iter().enumerate() {
            maps.fixed_rows_mut::<3>(3 * k).copy_from(block);
        }
        let mode = FastMode {
            shift,
            e,
            e_norm,
            w0,
            series,
            series_reach,
            vanishes_after,
            p,
            q,
            maps,
            theta_offset: q_f_inv * w0,
        };
        mode.w0.iter().all(|v| v.is_finite()).then_some(mode)
    }

    /// e^{τF} w₀ = e^{−λ̄τ} e^{τE} w₀: the series within its reach, else the Taylor series of
    /// e^{hE} on substeps with ‖hE‖ ≤ ½.
    fn transient(&self, tau: f64) -> Vector3<f64> {
        // Beyond that the mode is zero (z continuous to 1e-30 A).
        if tau > self.vanishes_after {
            return Vector3::zeros();
        }
        let x = self.e_norm * tau;
        if tau <= self.series_reach {
            // Horner on the series's first terms (all of them at the reach's end).
            let order = terms(x);
            let mut w = self.series[order - 1];
            for term in self.series[..order - 1].iter().rev() {
                w = w * tau + term;
            }
            return w * (-self.shift * tau).exp();
        }
        let substeps = ((x / 0.5).ceil() as usize).max(1);
        let h = tau / substeps as f64;
        let he = self.e * h;
        let decay = (-self.shift * h).exp();
        let order = terms(self.e_norm * h);
        let mut w = self.w0;
        for _ in 0..substeps {
            let mut term = w;
            let mut sum = w;
            for k in 1..order {
                term = he * term / k as f64;
                sum += term;
            }
            w = sum * decay;
        }
        w
    }

    /// z(τ) and ż(τ), τ from the call's start.
    fn at(&self, tau: f64) -> (PlantState, PlantState) {
        let m = self.maps * self.transient(tau);
        let mut z: PlantState = m.fixed_rows::<9>(0).into();
        let mut theta = z.fixed_rows_mut::<3>(0);
        theta -= &self.theta_offset;
        let mut dz = PlantState::zeros();
        dz.fixed_rows_mut::<3>(0).copy_from(&m.fixed_rows::<3>(3));
        dz.fixed_rows_mut::<6>(3).copy_from(&m.fixed_rows::<6>(9));
        (z, dz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PlantParams;
    use std::cell::Cell;

    fn tol(rel: f64) -> Tolerance {
        Tolerance {
            rel,
            abs: rel,
            max_steps: 10_000_000,
        }
    }

    /// A held-voltage command per 1 ms step: a slow sweep plus steps, peak `amplitude` volts.
    fn command(n: usize, amplitude: f64) -> Vector3<f64> {
        let t = n as f64 * 1e-3;
        let jump = if (n / 37).is_multiple_of(2) {
            1.0
        } else {
            -0.6
        };
        Vector3::new(
            amplitude * ((3.0 * t).sin() * 0.7 + 0.3 * jump),
            -amplitude * (5.0 * t + 0.4).sin() * 0.8 + 0.2 * amplitude * jump,
            amplitude * (0.5 * (2.0 * t).cos() + 0.5 * (17.0 * t).sin()),
        )
    }

    /// Runs `steps` held steps of `h` with `integrator`, against DP5 at 1e-13: the max error
    /// (scaled like the error norm, 1 + |x|) and the right-hand sides per step.
    fn run(
        plant: &Plant,
        mut integrator: PlantIntegrator,
        rel: f64,
        steps: usize,
        h: f64,
        amplitude: f64,
    ) -> (f64, f64) {
        let mut x = plant::initial_state(&Vector3::new(0.4, 0.0, 0.5), &Vector3::zeros());
        let mut x_ref = x;
        let mut reference = Dopri5::default();
        let evals = Cell::new(0u64);
        let mut err: f64 = 0.0;
        for n in 0..steps {
            let u = command(n, amplitude);
            let t = n as f64 * h;
            let rhs = |x: &PlantState| {
                evals.set(evals.get() + 1);
                plant.derivative(x, &u)
            };
            let dx0 = rhs(&x);
            integrator
                .integrate_with(plant, rhs, t, &mut x, dx0, t + h, &tol(rel))
                .unwrap();
            reference
                .integrate(
                    |_, x| plant.derivative(x, &u),
                    t,
                    &mut x_ref,
                    t + h,
                    &tol(1e-13),
                )
                .unwrap();
            let e = (x - x_ref).component_div(&x_ref.map(|v| 1.0 + v.abs()));
            err = err.max(e.amax());
        }
        (err, evals.get() as f64 / steps as f64)
    }

    #[test]
    fn matches_a_tight_dp5_reference_over_held_voltage_steps() {
        // 1 s of 1 ms held voltages, within ±12 V and up to 20 V (saturated), at rel_tol 1e-9.
        let plant = Plant::new(PlantParams::default(), Actuation::Motors).unwrap();
        for amplitude in [6.0, 20.0] {
            let split = PlantIntegrator::split();
            let (err, evals) = run(&plant, split, 1e-9, 1000, 1e-3, amplitude);
            let dp = PlantIntegrator::dormand_prince();
            let (err_dp, evals_dp) = run(&plant, dp, 1e-9, 1000, 1e-3, amplitude);
            println!("{amplitude} V: split {err:.2e} {evals:.1}/step, DP5 {err_dp:.2e} {evals_dp:.1}/step");
            assert!(err < 3e-9, "error {err:e} at {amplitude} V");
            assert!(evals < evals_dp / 3.0, "{evals} right-hand sides a step");
        }
    }

    #[test]
    fn long_and_short_steps_match_the_reference() {
        // One held voltage per call over calls from 0.1 ms to 10 s (the transient restarts in
        // each); the error stays at the tolerance's level.
        let plant = Plant::new(PlantParams::default(), Actuation::Motors).unwrap();
        for (h, steps) in [(1e-4, 200), (0.01, 50), (0.3, 5), (10.0, 1)] {
            let split = PlantIntegrator::split();
            let (err, _) = run(&plant, split, 1e-9, steps, h, 8.0);
            println!("h {h}: error {err:.2e}");
            assert!(err < 1e-8, "error {err:e} with {h} s steps");
        }
    }

    #[test]
    fn tolerance_controls_the_error() {
        let plant = Plant::new(PlantParams::default(), Actuation::Motors).unwrap();
        let split = PlantIntegrator::split();
        let (e6, _) = run(&plant, split, 1e-6, 300, 1e-3, 20.0);
        let (e11, _) = run(&plant, split, 1e-11, 300, 1e-3, 20.0);
        assert!(e6 < 3e-6 && e11 < 3e-11 && e11 < e6 / 1e3, "{e6:e} {e11:e}");
    }

    #[test]
    fn torque_mode_is_plain_dormand_prince() {
        let plant = Plant::new(PlantParams::default(), Actuation::Torques).unwrap();
        let mut a = PlantIntegrator::split();
        let mut b = PlantIntegrator::dormand_prince();
        let mut xa = plant::initial_state(&Vector3::new(0.4, 0.0, 0.5), &Vector3::zeros());
        let mut xb = xa;
        for n in 0..50 {
            let (t, u) = (n as f64 * 1e-3, command(n, 0.3));
            a.integrate(&plant, &u, t, &mut xa, t + 1e-3, &tol(1e-9), &mut None)
                .unwrap();
            b.integrate(&plant, &u, t, &mut xb, t + 1e-3, &tol(1e-9), &mut None)
                .unwrap();
        }
        assert_eq!(xa, xb);
    }

    #[test]
    fn the_series_holds_the_terms_its_reach_needs() {
        assert_eq!(terms(0.5), MAX_TERMS);
        let (mut order, mut bound) = (1, 0.5);
        while bound > 1e-17 {
            order += 1;
            bound *= 0.5 / order as f64;
        }
        assert_eq!(order, MAX_TERMS);
    }

    #[test]
    fn the_known_rate_changes_no_result_and_is_taken_at_the_state_reached() {
        for (actuation, amplitude) in [(Actuation::Motors, 20.0), (Actuation::Torques, 0.3)] {
            let plant = Plant::new(PlantParams::default(), actuation).unwrap();
            for integrator in [PlantIntegrator::split(), PlantIntegrator::dormand_prince()] {
                let (mut a, mut b) = (integrator, integrator);
                let mut xa = plant::initial_state(&Vector3::new(0.4, -0.2, 0.5), &Vector3::zeros());
                let mut xb = xa;
                let mut known = None;
                for n in 0..60 {
                    let (t, u) = (n as f64 * 1e-3, command(n, amplitude));
                    a.integrate(&plant, &u, t, &mut xa, t + 1e-3, &tol(1e-9), &mut None)
                        .unwrap();
                    b.integrate(&plant, &u, t, &mut xb, t + 1e-3, &tol(1e-9), &mut known)
                        .unwrap();
                    assert_eq!(xa, xb, "{actuation:?} step {n}");
                    let rate = known.expect("the last stage is at the state reached");
                    let next = command(n + 1, amplitude);
                    let from_known = rate.derivative(&plant, &xb, &next);
                    match actuation {
                        Actuation::Motors => {
                            assert_eq!(from_known, Some(plant.derivative(&xb, &next)))
                        }
                        Actuation::Torques => assert_eq!(from_known, None),
                    }
                    assert_eq!(
                        rate.derivative(&plant, &xb, &u),
                        Some(plant.derivative(&xb, &u))
                    );
                }
                // Not for another state or another plant.
                let rate = known.unwrap();
                let moved = xb * (1.0 + 1e-12);
                assert_eq!(
                    rate.derivative(&plant, &moved, &command(0, amplitude)),
                    None
                );
                let mut params = PlantParams::default();
                params.arm.m[2] *= 1.1;
                let other = Plant::new(params, actuation).unwrap();
                assert_eq!(rate.derivative(&other, &xb, &command(0, amplitude)), None);
            }
        }
    }

    /// Measures both integrators (docs/model.md §15): `cargo test -p arm-model --release
    /// survey -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn survey() {
        let plant = Plant::new(PlantParams::default(), Actuation::Motors).unwrap();
        for amplitude in [6.0, 20.0] {
            for (name, integ) in [
                ("split", PlantIntegrator::split()),
                ("dp5", PlantIntegrator::dormand_prince()),
            ] {
                let (err, evals) = run(&plant, integ, 1e-9, 1000, 1e-3, amplitude);
                println!("{name} amplitude {amplitude}: err {err:.2e}, evals/step {evals:.2}");
            }
        }
    }
}
