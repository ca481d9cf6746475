//! Forward kinematics of the planar arm (docs/model.md §1, thesis 2.7).

use crate::arm::absolute_angles;
use crate::params::ArmParams;
use nalgebra::Vector3;

/// End-effector pose: tip position (x, y, z) [m] (z = 0 in the planar arm's plane) and the
/// planar arm's orientation θ4 = φ3 [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipPose {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub phi: f64,
}

/// p = l1 u1 + l2 u2 + l3 u3 with u_k = (sin φ_k, −cos φ_k).
pub fn tip_pose(arm: &ArmParams, theta: &Vector3<f64>) -> TipPose {
    let phi = absolute_angles(theta);
    let (mut x, mut y) = (0.0, 0.0);
    for k in 0..3 {
        x += arm.l[k] * phi[k].sin();
        y -= arm.l[k] * phi[k].cos();
    }
    TipPose {
        x,
        y,
        z: 0.0,
        phi: phi[2],
    }
}

/// Why a Cartesian goal has no joint solution.
#[derive(Clone, Debug, PartialEq)]
pub struct Unreachable {
    /// Distance of the wrist point (tip minus link 3) from the base [m].
    pub wrist_distance: f64,
    /// The wrist distances links 1 and 2 can reach, [|l1 − l2|, l1 + l2].
    pub reach: (f64, f64),
}

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the goal is out of reach: its wrist point (tip minus link 3) is {:.4} m from the base, \
             but links 1 and 2 reach only {:.4} m to {:.4} m",
            self.wrist_distance, self.reach.0, self.reach.1
        )
    }
}

/// Inverse kinematics (thesis 2.11, 2.17, 2.18): the joint angles that put the tip at (x, y)
/// with orientation θ4. The wrist point p − l3 u(θ4) is solved as a two-link problem;
/// `elbow` = +1 or −1 picks the sign of θ2. Then θ3 = θ4 − θ1 − θ2.
pub fn inverse_kinematics(
    arm: &ArmParams,
    x: f64,
    y: f64,
    theta4: f64,
    elbow: f64,
) -> Result<Vector3<f64>, Unreachable> {
    let [l1, l2, l3] = arm.l;
    let (wx, wy) = (x - l3 * theta4.sin(), y + l3 * theta4.cos());
    let r2 = wx * wx + wy * wy;
    let cos2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    let reach = ((l1 - l2).abs(), l1 + l2);
    if !(-1.0..=1.0).contains(&cos2) {
        return Err(Unreachable {
            wrist_distance: r2.sqrt(),
            reach,
        });
    }
    let theta2 = elbow.signum() * cos2.acos();
    // With u(φ) = (sin φ, −cos φ), the wrist direction's angle from the downward vertical:
    let beta = wx.atan2(-wy);
    let theta1 = beta - (l2 * theta2.sin()).atan2(l1 + l2 * theta2.cos());
    Ok(Vector3::new(theta1, theta2, theta4 - theta1 - theta2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn inverse_kinematics_inverts_forward_kinematics() {
        let arm = ArmParams::default();
        for (theta, elbow) in [
            (Vector3::new(0.3, 0.8, -0.4), 1.0),
            (Vector3::new(-1.2, -0.5, 0.9), -1.0),
            (Vector3::new(PI / 6.0, PI / 4.0, PI / 3.0), 1.0),
        ] {
            let tip = tip_pose(&arm, &theta);
            let back = inverse_kinematics(&arm, tip.x, tip.y, tip.phi, elbow).unwrap();
            assert!((back - theta).norm() < 1e-12, "{back} vs {theta}");
        }
        let err = inverse_kinematics(&arm, 0.5, 0.0, 0.0, 1.0).unwrap_err();
        assert!(err.wrist_distance > err.reach.1);
        assert!(err.to_string().contains("0.3140 m"), "{err}");
    }

    #[test]
    fn hanging_and_horizontal_poses() {
        let arm = ArmParams::default();
        let down = tip_pose(&arm, &Vector3::zeros());
        assert!(down.x.abs() < 1e-15 && (down.y + 3.0 * 0.157).abs() < 1e-15);
        let side = tip_pose(&arm, &Vector3::new(PI / 2.0, 0.0, 0.0));
        assert!((side.x - 0.471).abs() < 1e-12 && side.y.abs() < 1e-12);
        let folded = tip_pose(&arm, &Vector3::new(0.0, PI, 0.0));
        // Link 1 hangs down, links 2 and 3 point straight up: y = −l1 + l2 + l3.
        assert!((folded.y - 0.157).abs() < 1e-12 && (folded.phi - PI).abs() < 1e-15);
    }
}
