//! When a kept SDRE gain is recomputed (docs/model.md §16): the error-controlled policy of
//! `gain_tolerance`.
//!
//! Each gain remembers the matrices it was designed at, and the policy measures their relative
//! change δ since (Frobenius norms): for the controller the closed loop the kept gain gives,
//! F = A(x) − B(x) K₀ against F₀ at its update; for the observer its SDC A(x̂) against A(x̂₀)
//! (its closed loop is dominated by L/h, which hides the change of A). To first order δ is how
//! far the kept gain is from the one the new pair would get, relative to itself, so what
//! keeping it costs the command is δ times the feedback term: δ ‖K₀ e‖ for the controller (e
//! the tracking error), and for the observer δ ‖K L₀ (y − C x̂⁻)‖ times the estimate's memory
//! (an error of the correction stays in the estimate for about 1/L_ii steps, L_ii the smallest
//! correction per step of a measured state). A gain is kept while that is within
//! `gain_tolerance` of the last torque command, and recomputed otherwise, when the step has
//! changed, or when there is no gain yet.
//!
//! Why not a fixed schedule: the feedback terms are large only in transients (the observer's
//! start from a wrong estimate, a fast reference), exactly where the pair moves fastest; on a
//! smooth quintic the tracking error is about 1e-6 rad and a gain several steps old changes the
//! command by far less than round-off of its feed-forward part. Why not the Riccati residual of
//! the kept solution under the new pair: it needs the new discretized pair (a matrix
//! exponential) at every point, about a quarter of an update's cost. [`GainMeasure::Residual`] keeps it
//! selectable for the controller's gain, and docs/model.md §16 has the measured comparison.

use crate::riccati::Matrix6;
use serde::{Deserialize, Serialize};

/// What decides that the controller's kept gain is stale (docs/model.md §16 measures both).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum GainMeasure {
    /// The relative change δ of the kept gain's closed loop, times its feedback, against the
    /// command (module documentation): the default.
    #[default]
    Drift,
    /// The relative Riccati residual of the kept solution under the point's pair, against
    /// `gain_tolerance` (the observer's gain keeps the drift measure).
    Residual,
}

/// What the policy remembers of a gain: the matrices it was designed at (module
/// documentation) and the step it was designed for, and how many updates were made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeptGain {
    designed: Option<(Matrix6, f64)>,
    /// Successful updates so far.
    pub updates: u32,
}

impl KeptGain {
    /// The relative change δ = ‖F − F₀‖_F / ‖F₀‖_F of the gain's matrix (module documentation)
    /// since its update (infinite when no gain is kept, it was designed for another step `h`,
    /// or the matrix could not be formed).
    pub fn drift(&self, matrix: Option<&Matrix6>, h: f64) -> f64 {
        match (self.designed.as_ref(), matrix) {
            (Some((f0, step)), Some(f)) if *step == h => (f - f0).norm() / f0.norm(),
            _ => f64::INFINITY,
        }
    }

    /// Whether the gain must be recomputed: δ times the feedback term's size `feedback`
    /// exceeds `tolerance` times the size `scale` of what it corrects (a NaN counts as stale).
    pub fn stale(
        &self,
        matrix: Option<&Matrix6>,
        h: f64,
        feedback: f64,
        scale: f64,
        tolerance: f64,
    ) -> bool {
        let error = self.drift(matrix, h) * feedback;
        // 0 · ∞ (no feedback yet, no gain) is NaN: stale.
        error.is_nan() || scale.is_nan() || error > tolerance * scale
    }

    /// Records a successful update whose gain's matrix is `matrix`, for the step `h`.
    pub fn record(&mut self, matrix: Option<Matrix6>, h: f64) {
        self.designed = matrix.map(|f| (f, h));
        self.updates += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gain_is_kept_only_while_its_matrices_have_not_moved() {
        let f0 = Matrix6::identity() * -2.0;
        let mut kept = KeptGain::default();
        assert!(kept.stale(Some(&f0), 1e-3, 0.0, 1.0, 1e-3), "no gain yet");
        kept.record(Some(f0), 1e-3);
        assert_eq!(kept.drift(Some(&f0), 1e-3), 0.0);
        let mut f = f0;
        f[(1, 0)] += 2.0 * 6f64.sqrt() * 1e-2; // ‖ΔF‖ = 1e-2 ‖F₀‖
        assert!((kept.drift(Some(&f), 1e-3) - 1e-2).abs() < 1e-15);
        // δ = 1e-2 on a feedback of 1e-4 of the command: an error of 1e-6.
        assert!(!kept.stale(Some(&f), 1e-3, 1e-4, 1.0, 2e-6));
        assert!(kept.stale(Some(&f), 1e-3, 1e-4, 1.0, 5e-7));
        assert!(kept.stale(Some(&f0), 2e-3, 0.0, 1.0, 1.0), "another step");
        assert!(kept.stale(None, 1e-3, 1e-4, 1.0, 1.0), "no matrix");
        assert_eq!(kept.updates, 1);
    }
}
