//! The continuous algebraic Riccati equation (CARE) of size 6, tuned for SDRE sequences.
//!
//! Solves for the stabilizing solution P = Pᵀ of
//!
//! ```text
//! Aᵀ P + P A − P G P + Q = 0,      G = B R⁻¹ Bᵀ ⪰ 0,  Q = Qᵀ ⪰ 0,
//! ```
//!
//! i.e. the P for which A − G P is Hurwitz. The controller passes G = B R⁻¹ Bᵀ; the observer's
//! dual equation A P + P Aᵀ − P Cᵀ R⁻¹ C P + Q = 0 is the same problem for (Aᵀ, Cᵀ R⁻¹ C). Taking
//! G instead of (B, R) makes the solver independent of the number of inputs or outputs.
//!
//! Methods:
//! - **cold start**: the matrix sign function of the Hamiltonian H = [[A, −G], [−Q, −Aᵀ]] with
//!   Byers' determinant scaling (Byers 1987; the method of Drake's CARE), then P from the
//!   stable invariant subspace by least squares, then Newton–Kleinman refinement;
//! - **warm start**: Newton–Kleinman (Kleinman 1968) from the previous solution: each step solves
//!   the Lyapunov equation (A − G Pₖ)ᵀ P + P (A − G Pₖ) + Q + Pₖ G Pₖ = 0, exactly, as a 21×21
//!   linear system in the unknowns of the symmetric P. Along an SDRE trajectory one or two steps
//!   reach machine precision. If the warm start fails or ends at a non-stabilizing solution, the
//!   cold start runs.
//!
//! Everything is on statically sized nalgebra matrices: no allocation.
//!
//! Why it is written here: no well-kept Rust crate offers a CARE that fits. `scirs2-linalg` has
//! one on heap-allocated `ndarray` matrices with a large dependency tree and no warm start, and
//! the `control-sys`-style crates have none; SLICOT (SB02MD) would need Fortran at build time.
//!
//! Errors are typed ([`RiccatiError`]); the solver never returns NaN. Its accuracy is reported
//! as the relative residual ‖Aᵀ P + P A − P G P + Q‖_F / (‖Q‖_F + 2 ‖Aᵀ P‖_F + ‖P G P‖_F).

use nalgebra::{SMatrix, SVector};

pub type Matrix6 = SMatrix<f64, 6, 6>;
type Matrix12 = SMatrix<f64, 12, 12>;
type Lyapunov = SMatrix<f64, 21, 21>;

/// Why no stabilizing solution was returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RiccatiError {
    /// A, G or Q contain NaN or infinite entries.
    NonFinite,
    /// The Hamiltonian has eigenvalues on (or numerically at) the imaginary axis, so there is
    /// no stabilizing solution: (A, B) not stabilizable or (Q, A) not detectable.
    NoStabilizingSolution,
    /// A linear system along the way was singular.
    Singular,
}

impl std::fmt::Display for RiccatiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RiccatiError::NonFinite => "the Riccati data are not finite",
            RiccatiError::NoStabilizingSolution => {
                "no stabilizing Riccati solution (not stabilizable or not detectable)"
            }
            RiccatiError::Singular => "a singular linear system in the Riccati solver",
        })
    }
}

impl std::error::Error for RiccatiError {}

/// A stabilizing solution and how it was found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Solution {
    pub p: Matrix6,
    /// Relative residual (see the module documentation).
    pub residual: f64,
    /// Newton–Kleinman steps taken.
    pub newton_steps: u32,
    /// Whether the warm start from the previous solution succeeded.
    pub warm: bool,
}

/// Relative size of a Newton correction after which the iteration stops: convergence is
/// quadratic, so what remains after a correction of 1e-11 is far below round-off (and the stall
/// test below catches the ill-conditioned cases where rounding ends convergence first). Stopping
/// here rather than at the stall saves one Lyapunov solve per warm start.
const CONVERGED: f64 = 1e-11;
const MAX_SIGN_ITERATIONS: usize = 100;
const MAX_NEWTON_WARM: u32 = 8;
const MAX_NEWTON_COLD: u32 = 30;

fn all_finite(m: &Matrix6) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// The relative residual of P.
pub fn residual(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> f64 {
    let atp = a.transpose() * p;
    let pgp = p * g * p;
    let res = atp + atp.transpose() - pgp + q;
    let scale = q.norm() + 2.0 * atp.norm() + pgp.norm();
    if scale == 0.0 {
        res.norm()
    } else {
        res.norm() / scale
    }
}

/// Position of x_ij (i ≤ j) among the 21 unknowns of a symmetric 6×6 matrix.
const fn sym_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    // Rows before row i hold 6 + 5 + … + (7 − i) unknowns.
    6 * i - i * i.saturating_sub(1) / 2 + j - i
}

/// Solves Fᵀ X + X F + W = 0 for symmetric X (W symmetric), by its 21 unknowns.
pub fn lyapunov(f: &Matrix6, w: &Matrix6) -> Result<Matrix6, RiccatiError> {
    let mut lhs = Lyapunov::zeros();
    let mut rhs = SVector::<f64, 21>::zeros();
    for i in 0..6 {
        for j in i..6 {
            let row = sym_index(i, j);
            rhs[row] = -w[(i, j)];
            for k in 0..6 {
                lhs[(row, sym_index(k, j))] += f[(k, i)];
                lhs[(row, sym_index(i, k))] += f[(k, j)];
            }
        }
    }
    let x = lhs.lu().solve(&rhs).ok_or(RiccatiError::Singular)?;
    if !x.iter().all(|v| v.is_finite()) {
        return Err(RiccatiError::Singular);
    }
    Ok(Matrix6::from_fn(|i, j| x[sym_index(i, j)]))
}

/// True if A − G P is Hurwitz. Cheap sufficient test first (Lyapunov: P ≻ 0 and
/// Q + P G P ≻ 0), eigenvalues otherwise.
pub fn is_stabilizing(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> bool {
    if p.cholesky().is_some() && (q + p * g * p).cholesky().is_some() {
        return true;
    }
    let closed = a - g * p;
    closed.complex_eigenvalues().iter().all(|z| z.re < 0.0)
}

/// The Riccati residual matrix Aᵀ P + P A − P G P + Q.
fn residual_matrix(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Matrix6 {
    let atp = a.transpose() * p;
    let r = atp + atp.transpose() - p * g * p + q;
    (r + r.transpose()) * 0.5
}

/// Newton–Kleinman from `p`, which must be stabilizing, in defect-correction form: each step
/// solves (A − G Pₖ)ᵀ Δ + Δ (A − G Pₖ) + Res(Pₖ) = 0 and sets Pₖ₊₁ = Pₖ + Δ. Solving for the
/// small correction rather than for Pₖ₊₁ itself keeps the Lyapunov solver's rounding relative to
/// Δ, which matters for the badly conditioned torque-mode problems. Stops when the correction no
/// longer shrinks (round-off reached). Returns P, its residual and the number of steps.
fn newton(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    mut p: Matrix6,
    max_steps: u32,
) -> Result<(Matrix6, f64, u32), RiccatiError> {
    let mut steps = 0;
    let mut last_change = f64::INFINITY;
    while steps < max_steps {
        let delta = lyapunov(&(a - g * p), &residual_matrix(a, g, q, &p))?;
        let change = delta.norm();
        steps += 1;
        if change.is_nan() || change >= last_change {
            break;
        }
        p += (delta + delta.transpose()) * 0.5;
        last_change = change;
        if change <= CONVERGED * p.norm() {
            break;
        }
    }
    Ok((p, residual(a, g, q, &p), steps))
}

/// sign(H) by the scaled Newton iteration.
fn sign(h: &Matrix12) -> Result<Matrix12, RiccatiError> {
    let mut z = *h;
    for _ in 0..MAX_SIGN_ITERATIONS {
        let lu = z.lu();
        let det = lu.determinant();
        let inv = lu
            .try_inverse()
            .ok_or(RiccatiError::NoStabilizingSolution)?;
        let c = if det.is_finite() && det != 0.0 {
            det.abs().powf(1.0 / 12.0)
        } else {
            1.0
        };
        let next = (z / c + inv * c) * 0.5;
        if !next.iter().all(|x| x.is_finite()) {
            return Err(RiccatiError::NoStabilizingSolution);
        }
        let change = (next - z).lp_norm(1);
        z = next;
        if change <= 1e-13 * z.lp_norm(1) {
            return Ok(z);
        }
    }
    Err(RiccatiError::NoStabilizingSolution)
}

/// Cold start: matrix sign function, then Newton–Kleinman refinement.
pub fn solve_cold(a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Solution, RiccatiError> {
    if !(all_finite(a) && all_finite(g) && all_finite(q)) {
        return Err(RiccatiError::NonFinite);
    }
    let mut h = Matrix12::zeros();
    h.fixed_view_mut::<6, 6>(0, 0).copy_from(a);
    h.fixed_view_mut::<6, 6>(0, 6).copy_from(&(-g));
    h.fixed_view_mut::<6, 6>(6, 0).copy_from(&(-q));
    h.fixed_view_mut::<6, 6>(6, 6).copy_from(&(-a.transpose()));
    let w = sign(&h)?;
    // The stable subspace [I; P] is the null space of W + I:
    // [W12; W22 + I] P = −[W11 + I; W21], solved by least squares.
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
    let p = (p + p.transpose()) * 0.5;
    if !all_finite(&p) || !is_stabilizing(a, g, q, &p) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    let (p, residual, newton_steps) = newton(a, g, q, p, MAX_NEWTON_COLD)?;
    finish(a, g, q, p, residual, newton_steps, false)
}

fn finish(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    p: Matrix6,
    residual: f64,
    newton_steps: u32,
    warm: bool,
) -> Result<Solution, RiccatiError> {
    if !all_finite(&p) || !residual.is_finite() || !is_stabilizing(a, g, q, &p) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    Ok(Solution {
        p,
        residual,
        newton_steps,
        warm,
    })
}

/// Warm start: Newton–Kleinman from `p0` (a solution for nearby data). Fails with
/// `NoStabilizingSolution` if `p0` does not stabilize the new (A, G).
pub fn solve_warm(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    p0: &Matrix6,
) -> Result<Solution, RiccatiError> {
    if !(all_finite(a) && all_finite(g) && all_finite(q)) {
        return Err(RiccatiError::NonFinite);
    }
    if !is_stabilizing(a, g, q, p0) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    let (p, residual, steps) = newton(a, g, q, *p0, MAX_NEWTON_WARM)?;
    finish(a, g, q, p, residual, steps, true)
}

/// The last two solutions of an SDRE sequence, for warm starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    last: Option<Matrix6>,
    before: Option<Matrix6>,
}

impl History {
    pub fn last(&self) -> Option<&Matrix6> {
        self.last.as_ref()
    }

    pub fn push(&mut self, p: Matrix6) {
        self.before = self.last.replace(p);
    }

    /// Solves the next equation of the sequence: Newton–Kleinman from the linear extrapolation
    /// 2Pₖ − Pₖ₋₁ (its error is second order in the step, so one Newton step fewer than from
    /// Pₖ), else from Pₖ, else the cold start. The solution is not recorded: call `push`.
    pub fn solve(&self, a: &Matrix6, g: &Matrix6, q: &Matrix6) -> Result<Solution, RiccatiError> {
        if let (Some(last), Some(before)) = (&self.last, &self.before) {
            let guess = last * 2.0 - before;
            if let Ok(s) = solve_warm(a, g, q, &guess) {
                if s.residual <= 1e-12 {
                    return Ok(s);
                }
            }
        }
        solve(a, g, q, self.last.as_ref())
    }
}

/// Solves with a warm start from `previous` when given, falling back to the cold start.
pub fn solve(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    previous: Option<&Matrix6>,
) -> Result<Solution, RiccatiError> {
    if let Some(p0) = previous {
        if let Ok(s) = solve_warm(a, g, q, p0) {
            if s.residual <= 1e-12 {
                return Ok(s);
            }
        }
    }
    solve_cold(a, g, q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sym_index_enumerates_the_upper_triangle() {
        let mut seen = [false; 21];
        for i in 0..6 {
            for j in i..6 {
                let k = sym_index(i, j);
                assert!(!seen[k]);
                seen[k] = true;
                assert_eq!(k, sym_index(j, i));
            }
        }
        assert!(seen.iter().all(|s| *s));
    }

    #[test]
    fn lyapunov_solves_its_equation() {
        let f = Matrix6::from_fn(|i, j| {
            if i == j {
                -2.0 - i as f64
            } else {
                0.3 * ((i * 7 + j * 3) % 5) as f64 - 0.6
            }
        });
        let w = Matrix6::from_fn(|i, j| 1.0 / (1.0 + i as f64 + j as f64));
        let x = lyapunov(&f, &w).unwrap();
        let r = f.transpose() * x + x * f + w;
        assert!(r.norm() < 1e-13, "{}", r.norm());
    }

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
