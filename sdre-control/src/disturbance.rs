//! The lumped joint-torque disturbance estimate (docs/model.md §12): what the nominal model
//! misses (parametric error, friction, a load), as a torque d on each joint, modelled as
//! constant and learned from the corrections the state estimator makes.
//!
//! The estimator predicts each step with the nominal model driven by the command the plant
//! received and by d̂. A torque d − d̂ the model lacks makes the prediction's joint speeds wrong
//! by about h M⁻¹ (d − d̂) after a step of h, and the estimator's correction at the next sample
//! undoes it: Δq̇ ≈ h M⁻¹ (d − d̂). So d̂ integrates the corrections,
//!
//! ```text
//! d̂ ← d̂ + M(q̂) Δq̇ / T,
//! ```
//!
//! which moves d̂ towards d by the fraction h/T per step: a first-order estimate with the time
//! constant T (`T_dist`) per joint. The correction Δq̇ comes from the sampled observer's
//! correction x̂ − x̂⁻, from the continuous observer's correction held over the step, or without
//! the observer from the measured speeds against a prediction made from the previous
//! measurement. Because the prediction uses the voltage or torque the plant received (after the
//! saturation and the current limit), a clipped command is not mistaken for a disturbance: the
//! estimate does not wind up. The law subtracts d̂ from its torque.
//!
//! An estimate from the corrections instead of a Riccati design of the observer augmented with
//! d: that would need the solvers at size 9 (45 unknowns in the symmetric operators instead of
//! 21), several times the step's cost; this one costs a 3×3 product per step and keeps the
//! observer's gains.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// The joint torque [N·m] beyond which a correction is not taken for a disturbance's: a
/// correction Δq̇ over a step h implies the torque error M Δq̇ / h. 1 N·m is about half the
/// motors' peak torque; the observer's first corrections from the thesis's wrong start imply
/// several N·m.
const GATE: f64 = 1.0;
/// Points in a row whose corrections must have stayed within the gate before the estimate
/// learns from them: the observer's start from a wrong estimate makes large corrections that
/// decay, which are no disturbance's.
const QUIET_POINTS: u32 = 30;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DisturbanceEstimate {
    /// d̂ [N·m].
    pub d_hat: Vector3<f64>,
    /// 1/T per joint [1/s].
    inverse_time: Vector3<f64>,
    /// Points in a row whose correction stayed within the gate.
    quiet: u32,
}

impl DisturbanceEstimate {
    /// From zero, with the time constants `t_dist` [s] (validated by the caller: > 0).
    pub fn new(t_dist: [f64; 3]) -> Self {
        DisturbanceEstimate {
            d_hat: Vector3::zeros(),
            inverse_time: Vector3::from_fn(|k, _| 1.0 / t_dist[k]),
            quiet: 0,
        }
    }

    /// Learns from the estimator's speed correction Δq̇ at a sample after a step of `h`, with the
    /// mass matrix `m` at the estimate. A correction that implies more than `GATE`, or none
    /// (nothing was predicted), restarts the count of quiet points.
    pub fn learn(&mut self, m: &Matrix3<f64>, speed_correction: Option<&Vector3<f64>>, h: f64) {
        let torque = speed_correction.map(|c| m * c);
        match torque {
            Some(t) if t.amax() <= GATE * h => {
                self.quiet = self.quiet.saturating_add(1);
                if self.quiet >= QUIET_POINTS {
                    self.d_hat += t.component_mul(&self.inverse_time);
                }
            }
            _ => self.quiet = 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::{Drive, Estimate, NominalModel};
    use crate::sdc::{split, thesis_state, Vector6};
    use arm_model::arm::ArmDynamics;
    use arm_model::params::ArmParams;

    #[test]
    fn a_constant_torque_is_learned_from_the_speed_corrections() {
        // The arm held at rest by the commanded gravity torque plus an unknown 0.05 N·m on
        // joint 2: predictions from the measured state miss it, the corrections teach it.
        let dynamics = ArmDynamics::bare(&ArmParams::default());
        let model = NominalModel::new(dynamics, Drive::Torques);
        let q = nalgebra::Vector3::new(0.4, -0.3, 0.2);
        let x = thesis_state(&q, &Vector3::zeros());
        let d_true = Vector3::new(0.0, 0.05, 0.0);
        let u = dynamics.gravity(&q);
        let h = 1e-3;
        let mut estimate = DisturbanceEstimate::new([0.02; 3]);
        for _ in 0..300 {
            // One step of the plant (with d) and of the prediction (with d̂) from the same state.
            let step = |d: &Vector3<f64>| {
                let mut e = Estimate::new(x);
                model
                    .integrate(&mut e, &u, d, &Vector6::zeros(), 0.0, h)
                    .unwrap();
                split(&e.x_hat).1
            };
            let correction = step(&d_true) - step(&estimate.d_hat);
            estimate.learn(&model.mass_matrix(&x), Some(&correction), h);
        }
        assert!(
            (estimate.d_hat - d_true).norm() < 1e-3 * d_true.norm(),
            "{}",
            estimate.d_hat
        );
    }
}
