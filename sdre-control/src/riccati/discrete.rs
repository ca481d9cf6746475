//! The discrete algebraic Riccati equation (DARE) of the sampled-data design: the stabilizing
//! P = Pᵀ of
//!
//! ```text
//! P = Aᵀ P (I + G P)⁻¹ A + Q,      G = B R⁻¹ Bᵀ ⪰ 0,  Q = Qᵀ ⪰ 0,
//! ```
//!
//! i.e. the P for which the closed loop F = (I + G P)⁻¹ A is Schur stable. With G = B R⁻¹ Bᵀ
//! this is AᵀPA − P − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q = 0 (scipy's `solve_discrete_are`), whose
//! gain is K = (R + BᵀPB)⁻¹ BᵀPA and F = A − B K. The observer's dual equation is the same
//! problem for (A_dᵀ, Cᵀ R⁻¹ C).
//!
//! Methods:
//! - **cold start** ([`solve_cold`]): the structure-preserving doubling algorithm (SDA; Chu,
//!   Fan, Lin and Wang 2004): A₀ = A, G₀ = G, H₀ = Q,
//!   Wₖ = I + Gₖ Hₖ, Aₖ₊₁ = Aₖ Wₖ⁻¹ Aₖ, Gₖ₊₁ = Gₖ + Aₖ Wₖ⁻¹ Gₖ Aₖᵀ, Hₖ₊₁ = Hₖ + Aₖᵀ Hₖ Wₖ⁻¹ Aₖ.
//!   Hₖ is the Riccati iteration started from 0 after 2ᵏ steps, so it converges quadratically to
//!   the stabilizing solution (at a rate ρ(F)^(2ᵏ)) without an eigenvalue decomposition; then
//!   Newton–Hewer refinement. Preferred to a Schur method here because it needs only 6×6 LU
//!   factorizations, which nalgebra does on the stack, and no ordered QZ (which nalgebra lacks);
//! - **warm start** ([`solve_warm`], [`solve`]): Newton–Hewer (Hewer 1971) from a previous
//!   solution in defect-correction form, each step an exact Stein solve
//!   Fₖᵀ Δ Fₖ − Δ + Res(Pₖ) = 0 (the derivative of P ↦ Aᵀ P (I + G P)⁻¹ A is Δ ↦ Fᵀ Δ F);
//! - **SDRE sequences**: [`History`], chord steps with a kept Stein factorization (see
//!   `history`).
//!
//! Stabilizing test: P ≻ 0 and P − Fᵀ P F ≻ 0 prove ρ(F) < 1 (discrete Lyapunov); the
//! eigenvalues of F otherwise. The accuracy is reported as the relative residual
//! ‖Aᵀ P F + Q − P‖_F / (‖P‖_F + ‖Aᵀ P F‖_F + ‖Q‖_F).

use super::history::{self, Equation, Evaluation};
use super::symmetric::{SymmetricLu, UNKNOWNS};
use super::{mul_over, Matrix6, RiccatiError, Solution, Support};

/// The DARE as an [`Equation`] of the shared solvers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Discrete;

/// The memory of a DARE sequence (the sampled design's).
pub type History = history::History<Discrete>;

/// Doubling steps before the cold start gives up: 2⁶⁰ Riccati iterations.
const MAX_DOUBLING: usize = 60;

/// F = (I + G P)⁻¹ A.
fn closed_loop(a: &Matrix6, g: &Matrix6, p: &Matrix6) -> Result<Matrix6, RiccatiError> {
    // G P over G's nonzero columns only (the observer's G is nonzero on the measured states).
    let support = Support::of(g);
    let gp = mul_over(g, p, &support.cols[..support.n_cols]);
    solve6(&(Matrix6::identity() + gp), a).ok_or(RiccatiError::Singular)
}

/// X with M X = B by Gaussian elimination with partial pivoting, or None if M is singular or X
/// not finite. Written out because it runs at every residual evaluation of the DARE and at
/// every observer gain: on the stack, with every row operation over whole rows of fixed length
/// 6 (which the compiler turns into vector instructions), faster than nalgebra's general LU
/// followed by its solve.
pub fn solve6(m: &Matrix6, b: &Matrix6) -> Option<Matrix6> {
    let mut a: [[f64; 6]; 6] = std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]));
    let mut r: [[f64; 6]; 6] = std::array::from_fn(|i| std::array::from_fn(|j| b[(i, j)]));
    for k in 0..6 {
        let pivot = (k + 1..6).fold(k, |p, i| if a[i][k].abs() > a[p][k].abs() { i } else { p });
        a.swap(k, pivot);
        r.swap(k, pivot);
        let d = a[k][k];
        if d == 0.0 || !d.is_finite() {
            return None;
        }
        let (ak, rk) = (a[k], r[k]);
        for i in k + 1..6 {
            let f = a[i][k] / d;
            for j in 0..6 {
                a[i][j] -= f * ak[j];
                r[i][j] -= f * rk[j];
            }
        }
    }
    let mut x = [[0.0; 6]; 6];
    for i in (0..6).rev() {
        let mut row = r[i];
        for j in i + 1..6 {
            let u = a[i][j];
            for (v, xj) in row.iter_mut().zip(&x[j]) {
                *v -= u * xj;
            }
        }
        x[i] = row.map(|v| v / a[i][i]);
    }
    let x = Matrix6::from_fn(|i, j| x[i][j]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The parts of Res(P) = Aᵀ P F + Q − P: F, P F and Aᵀ P F; None if I + G P is singular.
struct Parts {
    f: Matrix6,
    pf: Matrix6,
    t: Matrix6,
}

fn residual_parts(a: &Matrix6, g: &Matrix6, p: &Matrix6) -> Option<Parts> {
    let f = closed_loop(a, g, p).ok()?;
    let pf = p * f;
    let t = a.tr_mul(&pf);
    Some(Parts { f, pf, t })
}

fn relative(res: &Matrix6, t: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
    let scale = p.norm() + t.norm() + q.norm();
    if scale == 0.0 {
        res.norm()
    } else {
        res.norm() / scale
    }
}

/// The relative residual of P (infinite if I + G P is singular).
pub fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
    match residual_parts(a, g, p) {
        Some(parts) => relative(&(parts.t + q - p), &parts.t, q, p),
        None => f64::INFINITY,
    }
}

/// Whether the closed loop F of P is Schur stable, given F and P F.
fn schur_stable(p: &Matrix6, (f, pf): &(Matrix6, Matrix6)) -> bool {
    if p.cholesky().is_some() && (p - f.tr_mul(pf)).cholesky().is_some() {
        return true;
    }
    f.complex_eigenvalues().iter().all(|z| z.norm() < 1.0)
}

/// True if (I + G P)⁻¹ A is Schur stable.
pub fn is_stabilizing(a: &Matrix6, g: &Matrix6, _q: &Matrix6, p: &Matrix6) -> bool {
    residual_parts(a, g, p).is_some_and(|parts| schur_stable(p, &(parts.f, parts.pf)))
}

impl Equation for Discrete {
    /// The closed loop F and P F.
    type Certificate = (Matrix6, Matrix6);

    fn closed_loop(a: &Matrix6, g: &Matrix6, p: &Matrix6) -> Result<Matrix6, RiccatiError> {
        closed_loop(a, g, p)
    }

    fn jacobian(f: &Matrix6) -> Result<SymmetricLu, RiccatiError> {
        SymmetricLu::stein(f)
    }

    fn residual_matrix(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Matrix6 {
        match residual_parts(a, g, p) {
            Some(parts) => {
                let r = parts.t + q - p;
                (r + r.transpose()) * 0.5
            }
            None => Matrix6::repeat(f64::NAN),
        }
    }

    fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
        residual(a, g, q, p)
    }

    fn evaluate(
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
        p: &Matrix6,
    ) -> Evaluation<(Matrix6, Matrix6)> {
        match residual_parts(a, g, p) {
            Some(Parts { f, pf, t }) => {
                let res = t + q - p;
                Evaluation {
                    rhs: UNKNOWNS.map(|(i, j)| -0.5 * (res[(i, j)] + res[(j, i)])),
                    relative: relative(&res, &t, q, p),
                    certificate: (f, pf),
                }
            }
            None => Evaluation {
                rhs: [f64::NAN; 21],
                relative: f64::INFINITY,
                certificate: (Matrix6::repeat(f64::NAN), Matrix6::repeat(f64::NAN)),
            },
        }
    }

    fn stabilizing(
        _a: &Matrix6,
        _g: &Matrix6,
        _q: &Matrix6,
        p: &Matrix6,
        e: &Evaluation<(Matrix6, Matrix6)>,
    ) -> bool {
        schur_stable(p, &e.certificate)
    }

    fn is_stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> bool {
        is_stabilizing(a, g, q, p)
    }

    /// The structure-preserving doubling algorithm (module documentation).
    fn initial(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Matrix6, RiccatiError> {
        let id = Matrix6::identity();
        let (mut ak, mut gk, mut hk) = (*a, *g, *q);
        for _ in 0..MAX_DOUBLING {
            let w = (id + gk * hk).lu();
            let (Some(w_a), Some(w_g)) = (w.solve(&ak), w.solve(&gk)) else {
                return Err(RiccatiError::NoStabilizingSolution);
            };
            let h_next = hk + ak.tr_mul(&(hk * w_a));
            let g_next = gk + ak * w_g * ak.transpose();
            ak *= w_a;
            gk = (g_next + g_next.transpose()) * 0.5;
            let change = (h_next - hk).norm();
            hk = (h_next + h_next.transpose()) * 0.5;
            if !(hk.iter().chain(gk.iter()).chain(ak.iter())).all(|x| x.is_finite()) {
                return Err(RiccatiError::NoStabilizingSolution);
            }
            if change <= 1e-15 * hk.norm() || ak.norm() == 0.0 {
                return Ok(hk);
            }
        }
        Err(RiccatiError::NoStabilizingSolution)
    }
}

history::entry_points!(Discrete, "doubling", "Newton–Hewer");

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;

    /// Decoupled scalar problems p = a² p / (1 + g p) + q: g p² + (1 − a² − g q) p − q = 0.
    #[test]
    fn scalar_problems_match_the_closed_form() {
        let a = Vector6::new(0.5, 1.0, 1.7, -2.5, 0.999, 1e-3);
        let g = Vector6::new(1.0, 0.3, 2.0, 1e-2, 1e3, 5.0);
        let q = Vector6::new(1.0, 2.0, 1e-3, 4.0, 1e-4, 0.0);
        let s = solve_cold(
            &Matrix6::from_diagonal(&a),
            &Matrix6::from_diagonal(&g),
            &Matrix6::from_diagonal(&q),
        )
        .unwrap();
        for k in 0..6 {
            let b = 1.0 - a[k] * a[k] - g[k] * q[k];
            let exact = (-b + (b * b + 4.0 * g[k] * q[k]).sqrt()) / (2.0 * g[k]);
            assert!(
                (s.p[(k, k)] - exact).abs() <= 1e-13 * exact.max(1.0),
                "{k}: {} vs {exact}",
                s.p[(k, k)]
            );
        }
        assert!(s.residual < 1e-14, "{:e}", s.residual);
        // Newton–Hewer from a stabilizing, wrong guess reaches the same P.
        let warm = solve_warm(
            &Matrix6::from_diagonal(&a),
            &Matrix6::from_diagonal(&g),
            &Matrix6::from_diagonal(&q),
            &(s.p * 1.5),
        )
        .unwrap();
        assert!((warm.p - s.p).norm() < 1e-12 * s.p.norm() && warm.warm);
    }

    #[test]
    fn solve6_agrees_with_nalgebra() {
        let m = Matrix6::from_fn(|i, j| {
            ((3 * i + 7 * j) % 11) as f64 - 5.0 + if i == j { 2.0 } else { 0.0 }
        });
        let b = Matrix6::from_fn(|i, j| (i as f64 - j as f64) * 0.3 + 1.0);
        let x = solve6(&m, &b).unwrap();
        let want = m.lu().solve(&b).unwrap();
        assert!((x - want).norm() < 1e-12 * want.norm());
        assert!((m * x - b).norm() < 1e-12 * b.norm());
        assert_eq!(solve6(&Matrix6::zeros(), &b), None);
    }

    #[test]
    fn unstabilizable_and_non_finite_data_are_errors() {
        // An unstable mode (|a| = 2) that no input reaches.
        let a = Matrix6::identity() * 2.0;
        let mut g = Matrix6::zeros();
        g[(0, 0)] = 1.0;
        let q = Matrix6::identity();
        assert!(solve_cold(&a, &g, &q).is_err());
        let mut bad = a;
        bad[(2, 3)] = f64::INFINITY;
        assert_eq!(solve_cold(&bad, &g, &q), Err(RiccatiError::NonFinite));
        // A guess that does not stabilize is refused by the warm start.
        let mut g_full = Matrix6::identity();
        g_full[(0, 0)] = 1.0;
        assert_eq!(
            solve_warm(&a, &g_full, &q, &Matrix6::zeros()),
            Err(RiccatiError::NoStabilizingSolution)
        );
    }
}
