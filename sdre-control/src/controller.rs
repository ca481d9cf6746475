//! The SDRE tracking controller (MODEL.md §7, thesis 3.3–3.5).
//!
//! Law: τ = M(q) q̈_ref + C(q, q̇) q̇_ref + D q̇_ref + G(q) + v, v = −R⁻¹ Bᵀ P e, e = x − x_ref,
//! with P the stabilizing solution of the CARE of the exact error SDC
//! ė = A(x) e + B(x) v, A = [[0, I], [0, −M⁻¹(C + D)]], B = [[0], [M⁻¹]]. The nominal model is
//! the bare arm when driving torques and includes the rotors' reflected inertia and friction
//! when driving motors. Voltage output inverts the motor quasi-statically:
//! i* = τ / (N K_m), V = R_a i* + K_g N q̇, saturated at ±V_max (the L_a di*/dt term is left out:
//! L_a/R_a = 0.74 ms is below the 1 ms communication step).

use crate::riccati::{History, Matrix6, RiccatiError};
use crate::sdc::{on_speeds, spans_state_space, split, tracking_error_sdc, Gain, Vector6};
use crate::trajectory::Reference;
use arm_model::arm::{ArmDynamics, LinkAngles};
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
            fallbacks,
            controllable,
            residual,
        } = source;
        (self.gain, self.fallbacks, self.controllable, self.residual) =
            (*gain, *fallbacks, *controllable, *residual);
        self.history.assign_from(history);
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

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SdreController {
    dynamics: ArmDynamics,
    q: Matrix6,
    r_inv: Vector3<f64>,
}

impl SdreController {
    /// `q_diag` in thesis order, `r_diag` per joint (validated by the caller: Q ≥ 0, R > 0).
    pub fn new(dynamics: ArmDynamics, q_diag: [f64; 6], r_diag: [f64; 3]) -> Self {
        SdreController {
            dynamics,
            q: Matrix6::from_diagonal(&q_diag.into()),
            r_inv: Vector3::from_fn(|k, _| 1.0 / r_diag[k]),
        }
    }

    pub fn dynamics(&self) -> &ArmDynamics {
        &self.dynamics
    }

    /// One gain update at the state `x` (thesis steps 2–8): controllability check, CARE solve
    /// warm-started from the last solution, K = R⁻¹ Bᵀ P. On failure the previous gain is kept
    /// and counted.
    pub fn update_gain(&self, x: &Vector6, state: &mut GainState) -> Result<(), GainFailure> {
        let result = self.try_gain(x, &mut state.history);
        match result {
            Ok((gain, p, residual)) => {
                state.gain = Some(gain);
                state.history.push(p);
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

    fn try_gain(
        &self,
        x: &Vector6,
        history: &mut History,
    ) -> Result<(Gain, Matrix6, f64), GainFailure> {
        let (q, qd) = split(x);
        let (a, m_inv) = tracking_error_sdc(&self.dynamics, &q, &qd)
            .ok_or(GainFailure::Riccati(RiccatiError::NonFinite))?;
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                b[(2 * i + 1, j)] = m_inv[(i, j)];
            }
        }
        if !spans_state_space(&a, &b, 3) {
            return Err(GainFailure::NotControllable);
        }
        let g = on_speeds(&(m_inv * Matrix3::from_diagonal(&self.r_inv) * m_inv));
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

    /// The joint torques for state `x`, reference `r` and the gain in use.
    pub fn torque(&self, x: &Vector6, r: &Reference, gain: Option<&Gain>) -> Vector3<f64> {
        let (q, qd) = split(x);
        let d = &self.dynamics;
        let link = LinkAngles::new(&q);
        let feedforward = d.mass_matrix_at(&link) * r.qdd
            + (d.coriolis_matrix_at(&link, &qd) + d.damping_matrix()) * r.qd
            + d.gravity_at(&link);
        let error = x - crate::sdc::thesis_state(&r.q, &r.qd);
        match gain {
            Some(k) => feedforward - k * error,
            None => feedforward,
        }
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
    use crate::sdc::thesis_state;
    use arm_model::params::ArmParams;

    #[test]
    fn at_rest_on_the_reference_the_torque_is_gravity() {
        let d = ArmDynamics::bare(&ArmParams::default());
        let c = SdreController::new(d, [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0], [0.05; 3]);
        let q = Vector3::new(0.5, 0.2, -0.1);
        let x = thesis_state(&q, &Vector3::zeros());
        let mut s = GainState::default();
        c.update_gain(&x, &mut s).unwrap();
        let r = Reference {
            q,
            qd: Vector3::zeros(),
            qdd: Vector3::zeros(),
        };
        let tau = c.torque(&x, &r, s.gain.as_ref());
        assert!((tau - d.gravity(&q)).norm() < 1e-12);
        assert!(s.residual < 1e-10 && s.controllable);
        // A warm second update at a nearby state reuses P.
        let x2 = x + Vector6::repeat(1e-3);
        c.update_gain(&x2, &mut s).unwrap();
        assert_eq!(s.fallbacks, 0);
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
