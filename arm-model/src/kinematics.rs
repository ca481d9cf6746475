//! Forward kinematics of the planar arm (MODEL.md §1, thesis 2.7).

use crate::arm::absolute_angles;
use crate::params::ArmParams;
use nalgebra::Vector3;

/// End-effector pose: tip position (x, y) [m] and orientation θ4 = φ3 [rad].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipPose {
    pub x: f64,
    pub y: f64,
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
    TipPose { x, y, phi: phi[2] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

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
