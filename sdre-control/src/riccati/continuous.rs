//! The continuous algebraic Riccati equation (CARE): the stabilizing P = Pᵀ of
//!
//! ```text
//! Aᵀ P + P A − P G P + Q = 0,      G = B R⁻¹ Bᵀ ⪰ 0,  Q = Qᵀ ⪰ 0,
//! ```
//!
//! i.e. the P for which A − G P is Hurwitz. The controller passes G = B R⁻¹ Bᵀ; the observer's
//! dual equation A P + P Aᵀ − P Cᵀ R⁻¹ C P + Q = 0 is the same problem for (Aᵀ, Cᵀ R⁻¹ C).
//!
//! Methods:
//! - **cold start** ([`solve_cold`]): the matrix sign function of the Hamiltonian
//!   H = [[A, −G], [−Q, −Aᵀ]] ([`super::sign`]), P from its stable invariant subspace by least
//!   squares, then Newton–Kleinman refinement;
//! - **warm start** ([`solve_warm`], [`solve`]): Newton–Kleinman (Kleinman 1968) from a
//!   previous solution, each step an exact Lyapunov solve (see `history` for the shared
//!   Newton and chord machinery);
//! - **SDRE sequences**: [`super::History`], chord steps with a kept Lyapunov factorization.
//!
//! The accuracy is reported as the relative residual
//! ‖Aᵀ P + P A − P G P + Q‖_F / (‖Q‖_F + 2 ‖Aᵀ P‖_F + ‖P G P‖_F).

use super::history::{self, Equation, Evaluation};
use super::sign::sign;
use super::symmetric::{SymmetricLu, UNKNOWNS};
use super::{mul_over, Matrix6, RiccatiError, Solution, Support};
use nalgebra::SMatrix;

type Matrix12 = SMatrix<f64, 12, 12>;

/// The CARE as an [`Equation`] of the shared solvers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Continuous;

/// The relative residual of P.
pub fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
    let atp = a.transpose() * p;
    let pgp = p * g * p;
    let res = atp + atp.transpose() - pgp + q;
    relative(&res, q.norm() + 2.0 * atp.norm() + pgp.norm())
}

fn relative(res: &Matrix6, scale: f64) -> f64 {
    if scale == 0.0 {
        res.norm()
    } else {
        res.norm() / scale
    }
}

/// True if A − G P is Hurwitz. Cheap sufficient test first (Lyapunov: P ≻ 0 and
/// Q + P G P ≻ 0), eigenvalues otherwise.
pub fn is_stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> bool {
    stabilizing(a, g, q, p, &(p * g * p))
}

/// [`is_stabilizing`] with P G P already at hand.
fn stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6, pgp: &Matrix6) -> bool {
    if p.cholesky().is_some() && (q + pgp).cholesky().is_some() {
        return true;
    }
    let closed = a - g * p;
    closed.complex_eigenvalues().iter().all(|z| z.re < 0.0)
}

impl Equation for Continuous {
    type Certificate = Matrix6;

    fn closed_loop(a: &Matrix6, g: &Matrix6, p: &Matrix6) -> Result<Matrix6, RiccatiError> {
        Ok(a - g * p)
    }

    fn jacobian(f: &Matrix6) -> Result<SymmetricLu, RiccatiError> {
        SymmetricLu::lyapunov(f)
    }

    fn residual_matrix(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Matrix6 {
        let atp = a.transpose() * p;
        let r = atp + atp.transpose() - p * g * p + q;
        (r + r.transpose()) * 0.5
    }

    fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
        residual(a, g, q, p)
    }

    fn evaluate(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Evaluation<Matrix6> {
        let support = Support::of(g);
        let atp = a.tr_mul(p);
        let gp = mul_over(g, p, &support.cols[..support.n_cols]);
        let pgp = mul_over(p, &gp, &support.rows[..support.n_rows]);
        let res = atp + atp.transpose() - pgp + q;
        Evaluation {
            rhs: UNKNOWNS.map(|(i, j)| -0.5 * (res[(i, j)] + res[(j, i)])),
            relative: relative(&res, q.norm() + 2.0 * atp.norm() + pgp.norm()),
            certificate: pgp,
        }
    }

    fn stabilizing(
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
        p: &Matrix6,
        e: &Evaluation<Matrix6>,
    ) -> bool {
        stabilizing(a, g, q, p, &e.certificate)
    }

    fn is_stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> bool {
        is_stabilizing(a, g, q, p)
    }

    /// P from the stable invariant subspace of the Hamiltonian: [I; P] is the null space of
    /// sign(H) + I, so [W12; W22 + I] P = −[W11 + I; W21], solved by least squares.
    fn initial(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Matrix6, RiccatiError> {
        let mut h = Matrix12::zeros();
        h.fixed_view_mut::<6, 6>(0, 0).copy_from(a);
        h.fixed_view_mut::<6, 6>(0, 6).copy_from(&(-g));
        h.fixed_view_mut::<6, 6>(6, 0).copy_from(&(-q));
        h.fixed_view_mut::<6, 6>(6, 6).copy_from(&(-a.transpose()));
        let w = sign(&h)?;
        let id = Matrix6::identity();
        let mut lhs = SMatrix::<f64, 12, 6>::zeros();
        lhs.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&w.fixed_view::<6, 6>(0, 6));
        lhs.fixed_view_mut::<6, 6>(6, 0)
            .copy_from(&(w.fixed_view::<6, 6>(6, 6) + id));
        let mut rhs = SMatrix::<f64, 12, 6>::zeros();
        rhs.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&(-(w.fixed_view::<6, 6>(0, 0) + id)));
        rhs.fixed_view_mut::<6, 6>(6, 0)
            .copy_from(&(-w.fixed_view::<6, 6>(6, 0)));
        let qr = lhs.qr();
        let p = qr
            .r()
            .solve_upper_triangular(&(qr.q().transpose() * rhs))
            .ok_or(RiccatiError::NoStabilizingSolution)?;
        Ok((p + p.transpose()) * 0.5)
    }
}

history::entry_points!(Continuous, "the matrix sign function", "Newton–Kleinman");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrators_match_the_closed_form() {
        // ẍ = u per axis, Q = I, R = 1: P = [[√3, 1], [1, √3]] per axis.
        let mut a = Matrix6::zeros();
        let mut g = Matrix6::zeros();
        for k in 0..3 {
            a[(2 * k, 2 * k + 1)] = 1.0;
            g[(2 * k + 1, 2 * k + 1)] = 1.0;
        }
        let q = Matrix6::identity();
        let s = solve_cold(&a, &g, &q).unwrap();
        let r3 = 3f64.sqrt();
        for k in 0..3 {
            assert!((s.p[(2 * k, 2 * k)] - r3).abs() < 1e-13);
            assert!((s.p[(2 * k, 2 * k + 1)] - 1.0).abs() < 1e-13);
            assert!((s.p[(2 * k + 1, 2 * k + 1)] - r3).abs() < 1e-13);
        }
        assert!(s.residual < 1e-14);
        let warm = solve_warm(&a, &g, &q, &(s.p * 1.3)).unwrap();
        assert!((warm.p - s.p).norm() < 1e-12 && warm.warm);
    }

    #[test]
    fn unstabilizable_and_non_finite_data_are_errors() {
        // An unstable mode that no input reaches.
        let a = Matrix6::identity();
        let mut g = Matrix6::zeros();
        g[(0, 0)] = 1.0;
        let q = Matrix6::identity();
        assert_eq!(
            solve_cold(&a, &g, &q),
            Err(RiccatiError::NoStabilizingSolution)
        );
        let mut bad = a;
        bad[(2, 3)] = f64::NAN;
        assert_eq!(solve_cold(&bad, &g, &q), Err(RiccatiError::NonFinite));
    }
}
