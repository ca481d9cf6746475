//! Quintic joint trajectories (docs/model.md §6, thesis chapter 5 with its coefficient misprint
//! corrected): q(t) = Σ a_j τ^j, τ = t − t0, from (q0, q̇0, q̈0) at t0 to (qf, q̇f, q̈f) at tf,
//! holding q0 before t0 and qf after tf.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Position, speed and acceleration of the reference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    pub q: Vector3<f64>,
    pub qd: Vector3<f64>,
    pub qdd: Vector3<f64>,
}

/// Boundary conditions of one joint.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Boundary {
    pub q: f64,
    pub qd: f64,
    pub qdd: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quintic {
    t0: f64,
    tf: f64,
    /// a_0..a_5 for each joint.
    coeffs: [[f64; 6]; 3],
    start: [Boundary; 3],
    end: [Boundary; 3],
}

fn coefficients(s: &Boundary, e: &Boundary, t: f64) -> [f64; 6] {
    let (t2, t3, t4, t5) = (t * t, t * t * t, t.powi(4), t.powi(5));
    [
        s.q,
        s.qd,
        s.qdd / 2.0,
        (20.0 * (e.q - s.q) - (8.0 * e.qd + 12.0 * s.qd) * t - (3.0 * s.qdd - e.qdd) * t2)
            / (2.0 * t3),
        (30.0 * (s.q - e.q) + (14.0 * e.qd + 16.0 * s.qd) * t + (3.0 * s.qdd - 2.0 * e.qdd) * t2)
            / (2.0 * t4),
        (12.0 * (e.q - s.q) - 6.0 * (e.qd + s.qd) * t + (e.qdd - s.qdd) * t2) / (2.0 * t5),
    ]
}

impl Quintic {
    /// From rest at `start` to rest at `goal` (zero boundary speeds and accelerations), as in
    /// thesis Tables 5–7.
    pub fn rest_to_rest(t0: f64, tf: f64, start: [f64; 3], goal: [f64; 3]) -> Self {
        let at_rest = |q: [f64; 3]| {
            q.map(|q| Boundary {
                q,
                qd: 0.0,
                qdd: 0.0,
            })
        };
        Self::new(t0, tf, at_rest(start), at_rest(goal))
    }

    /// Requires tf > t0 (checked by the caller, which names the parameters).
    pub fn new(t0: f64, tf: f64, start: [Boundary; 3], end: [Boundary; 3]) -> Self {
        let coeffs = std::array::from_fn(|k| coefficients(&start[k], &end[k], tf - t0));
        Quintic {
            t0,
            tf,
            coeffs,
            start,
            end,
        }
    }

    pub fn at(&self, t: f64) -> Reference {
        let mut r = Reference {
            q: Vector3::zeros(),
            qd: Vector3::zeros(),
            qdd: Vector3::zeros(),
        };
        for k in 0..3 {
            let (q, qd, qdd) = if t <= self.t0 {
                (self.start[k].q, 0.0, 0.0)
            } else if t >= self.tf {
                (self.end[k].q, 0.0, 0.0)
            } else {
                let a = &self.coeffs[k];
                let s = t - self.t0;
                (
                    a[0] + s * (a[1] + s * (a[2] + s * (a[3] + s * (a[4] + s * a[5])))),
                    a[1] + s * (2.0 * a[2] + s * (3.0 * a[3] + s * (4.0 * a[4] + s * 5.0 * a[5]))),
                    2.0 * a[2] + s * (6.0 * a[3] + s * (12.0 * a[4] + s * 20.0 * a[5])),
                )
            };
            r.q[k] = q;
            r.qd[k] = qd;
            r.qdd[k] = qdd;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meets_all_six_boundary_conditions() {
        let s = Boundary {
            q: 0.1,
            qd: 0.3,
            qdd: -0.2,
        };
        let e = Boundary {
            q: 0.9,
            qd: -0.1,
            qdd: 0.5,
        };
        let traj = Quintic::new(1.0, 3.0, [s; 3], [e; 3]);
        let eps = 1e-9;
        let a = traj.at(1.0 + eps);
        let b = traj.at(3.0 - eps);
        assert!(
            (a.q[0] - s.q).abs() < 1e-8
                && (a.qd[0] - s.qd).abs() < 1e-8
                && (a.qdd[0] - s.qdd).abs() < 1e-7
        );
        assert!(
            (b.q[1] - e.q).abs() < 1e-8
                && (b.qd[1] - e.qd).abs() < 1e-8
                && (b.qdd[1] - e.qdd).abs() < 1e-7
        );
        // Derivatives are consistent (finite differences).
        let t = 2.1;
        let h = 1e-6;
        let fd = (traj.at(t + h).q[2] - traj.at(t - h).q[2]) / (2.0 * h);
        assert!((fd - traj.at(t).qd[2]).abs() < 1e-8);
        let fd2 = (traj.at(t + h).qd[2] - traj.at(t - h).qd[2]) / (2.0 * h);
        assert!((fd2 - traj.at(t).qdd[2]).abs() < 1e-7);
        // Hold outside [t0, tf].
        assert_eq!(traj.at(0.0).q[0], 0.1);
        assert_eq!(traj.at(5.0).q[0], 0.9);
    }

    #[test]
    fn rest_to_rest_peak_speed_is_15_over_8() {
        let r = Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], [1.0; 3]).at(1.0);
        assert!((r.q[0] - 0.5).abs() < 1e-15);
        assert!((r.qd[0] - 15.0 / 16.0).abs() < 1e-14);
    }
}
