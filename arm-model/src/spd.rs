//! The 3×3 symmetric positive definite solves of the dynamics: M θ̈ = r at every right-hand side
//! (plant and nominal model), and M⁻¹ in the SDC factorisations and the plant's fast mode.
//!
//! Hand-written because it is the loop's single largest cost through nalgebra: its `cholesky()`
//! is written for any dimension (column views, loops, three square roots) and took a fifth of
//! the default loop's time. The unrolled LDLᵀ here takes no square root and one division per
//! pivot, and refuses what nalgebra's refuses: a pivot that is not positive (or is NaN).

use nalgebra::{Matrix3, Vector3};

/// 1 / d for a positive pivot d; None for zero, negative or NaN.
fn pivot(d: f64) -> Option<f64> {
    (d > 0.0).then(|| 1.0 / d)
}

/// M = L D Lᵀ with L unit lower-triangular, from M's lower triangle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ldl3 {
    l10: f64,
    l20: f64,
    l21: f64,
    /// 1 / D.
    inv_d: [f64; 3],
}

impl Ldl3 {
    /// The factorisation, or None when `m` is not positive definite.
    pub fn new(m: &Matrix3<f64>) -> Option<Self> {
        let inv_d0 = pivot(m[(0, 0)])?;
        let (l10, l20) = (m[(1, 0)] * inv_d0, m[(2, 0)] * inv_d0);
        let inv_d1 = pivot(m[(1, 1)] - l10 * m[(1, 0)])?;
        let e21 = m[(2, 1)] - l20 * m[(1, 0)];
        let l21 = e21 * inv_d1;
        let inv_d2 = pivot(m[(2, 2)] - l20 * m[(2, 0)] - l21 * e21)?;
        Some(Ldl3 {
            l10,
            l20,
            l21,
            inv_d: [inv_d0, inv_d1, inv_d2],
        })
    }

    /// M⁻¹ b.
    pub fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let Ldl3 { l10, l20, l21, .. } = *self;
        let z1 = b[1] - l10 * b[0];
        let z2 = b[2] - l20 * b[0] - l21 * z1;
        let x2 = z2 * self.inv_d[2];
        let x1 = z1 * self.inv_d[1] - l21 * x2;
        let x0 = b[0] * self.inv_d[0] - l10 * x1 - l20 * x2;
        Vector3::new(x0, x1, x2)
    }

    /// M⁻¹ (symmetric: L⁻ᵀ D⁻¹ L⁻¹).
    pub fn inverse(&self) -> Matrix3<f64> {
        let Ldl3 { l10, l20, l21, .. } = *self;
        // L⁻¹ = [[1, 0, 0], [−l10, 1, 0], [a, −l21, 1]] with a = l21 l10 − l20.
        let a = l21 * l10 - l20;
        let [d0, d1, d2] = self.inv_d;
        let m22 = d2;
        let m21 = -l21 * d2;
        let m20 = a * d2;
        let m11 = d1 + l21 * l21 * d2;
        let m10 = -l10 * d1 - l21 * a * d2;
        let m00 = d0 + l10 * l10 * d1 + a * a * d2;
        Matrix3::new(m00, m10, m20, m10, m11, m21, m20, m21, m22)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(k: f64) -> Matrix3<f64> {
        let a = Matrix3::new(2.0, 0.3, -0.1, 0.4 * k, 1.5, 0.2, -0.3, 0.1 * k, 0.9);
        a * a.transpose() + Matrix3::identity() * 0.05
    }

    #[test]
    fn solves_and_inverts_like_nalgebra() {
        for k in [-3.0, -0.5, 0.0, 1.0, 4.0] {
            let m = spd(k);
            let ldl = Ldl3::new(&m).unwrap();
            let chol = m.cholesky().unwrap();
            let b = Vector3::new(0.7, -1.3, 2.1);
            let scale = m.norm() * chol.inverse().norm();
            assert!((ldl.solve(&b) - chol.solve(&b)).norm() <= 1e-14 * scale * b.norm());
            assert!(
                (ldl.inverse() - chol.inverse()).norm() <= 1e-14 * scale * chol.inverse().norm()
            );
            assert!((m * ldl.inverse() - Matrix3::identity()).norm() <= 1e-14 * scale);
        }
    }

    #[test]
    fn refuses_what_is_not_positive_definite() {
        let indefinite = Matrix3::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0);
        assert!(Ldl3::new(&indefinite).is_none());
        assert!(indefinite.cholesky().is_none());
        let mut last_pivot = Matrix3::identity();
        last_pivot[(2, 2)] = 0.0;
        assert!(Ldl3::new(&last_pivot).is_none());
        let mut nan = Matrix3::identity();
        nan[(1, 1)] = f64::NAN;
        assert!(Ldl3::new(&nan).is_none());
    }
}
