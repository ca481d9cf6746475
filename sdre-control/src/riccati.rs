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
//! - **warm start** ([`solve_warm`], [`solve`]): Newton–Kleinman (Kleinman 1968) from a
//!   previous solution: each step solves the Lyapunov equation
//!   (A − G Pₖ)ᵀ Δ + Δ (A − G Pₖ) + Res(Pₖ) = 0 exactly, as a 21×21 linear system in the
//!   unknowns of the symmetric Δ (built and LU-factored at every step). Along an SDRE trajectory
//!   two or three steps reach round-off;
//! - **SDRE sequences** ([`History::solve`]): the chord method, or simplified Newton (Kelley,
//!   *Iterative Methods for Linear and Nonlinear Equations*, SIAM 1995, §5.4), with the Jacobian
//!   frozen at an earlier closed loop F₀ = A₀ − G₀ P₀ of the sequence. [`History`] keeps the
//!   inverse of F₀'s Lyapunov operator; from the extrapolation 3Pₖ − 3Pₖ₋₁ + Pₖ₋₂ of the last
//!   three solutions, each correction solves F₀ᵀ Δ + Δ F₀ + Res(P) = 0 by one 21×21
//!   matrix-vector product, so a solve costs a few residual evaluations instead of building and
//!   factoring an operator per step. The iteration converges linearly at a rate of about the
//!   relative change of the closed loop since F₀ (1e-4 to 1e-2 at 1 ms steps); it stops at the
//!   relative residual 1e-13, or when a correction gains less than a factor 2 (round-off). When
//!   the rate climbs above 1e-2 the operator is refactored at the new solution; when the chord
//!   steps do not reach 1e-12 (a jump in A, a failed previous update), Newton–Kleinman runs
//!   from the extrapolation, then from Pₖ, then the cold start, and the factorization of its
//!   last step is kept. The stored inverse only affects the rate: the accuracy reached is set
//!   by the residual evaluation, as for Newton–Kleinman.
//!
//! Every path ends with the stabilizing test (A − G P Hurwitz) and the residual of the P
//! returned.
//!
//! Everything is on statically sized matrices and arrays: no allocation.
//!
//! Why it is written here: no well-kept Rust crate offers a CARE that fits. `scirs2-linalg` has
//! one on heap-allocated `ndarray` matrices with a large dependency tree and no warm start, and
//! the `control-sys`-style crates have none; SLICOT (SB02MD) would need Fortran at build time.
//!
//! Errors are typed ([`RiccatiError`]); the solver never returns NaN. Its accuracy is reported
//! as the relative residual ‖Aᵀ P + P A − P G P + Q‖_F / (‖Q‖_F + 2 ‖Aᵀ P‖_F + ‖P G P‖_F).

use nalgebra::SMatrix;

pub type Matrix6 = SMatrix<f64, 6, 6>;
type Matrix12 = SMatrix<f64, 12, 12>;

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
    /// Chord corrections taken with a kept factorization (History::solve only).
    pub chord_steps: u32,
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
/// The chord method stops at this relative residual…
const CHORD_TARGET: f64 = 1e-13;
/// …and gives up after this many corrections, or when a correction reduces the residual by less
/// than the factor `CHORD_STALL`; its result is used if its residual is below `CHORD_ACCEPT` (the
/// acceptance bound of the Newton warm start), else Newton–Kleinman takes over.
const MAX_CHORD: u32 = 4;
const CHORD_STALL: f64 = 0.5;
const CHORD_ACCEPT: f64 = 1e-12;
/// Contraction factors are measured only from residuals above this (below it round-off, not
/// the frozen Jacobian, limits the contraction).
const CHORD_RATE_FLOOR: f64 = 1e-11;
/// A chord solve whose last correction contracted the residual by less than this factor
/// refactors the operator at its solution for the next solve.
const REFACTOR_RATE: f64 = 1e-2;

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

/// The (i, j) of each of the 21 unknowns, i ≤ j (the inverse of [`sym_index`]).
const UNKNOWNS: [(usize, usize); 21] = {
    let mut out = [(0, 0); 21];
    let mut i = 0;
    while i < 6 {
        let mut j = i;
        while j < 6 {
            out[sym_index(i, j)] = (i, j);
            j += 1;
        }
        i += 1;
    }
    out
};

/// The LU factors, with partial pivoting, of the 21×21 Lyapunov operator X ↦ Fᵀ X + X F on
/// symmetric X. Stored by columns (`cols[j][i]` is entry (i, j)): the unit lower triangle L
/// below the diagonal, U on and above it. Both the elimination and the triangular solves run
/// along columns, as contiguous axpy updates rather than chains of dependent dot-product sums.
#[derive(Clone, Copy)]
struct LyapunovLu {
    cols: [[f64; 21]; 21],
    /// Row k was swapped with row `pivots[k]` ≥ k at elimination step k.
    pivots: [u8; 21],
}

impl LyapunovLu {
    /// Builds the operator of F and factors it (Gaussian elimination with partial pivoting,
    /// ~6 200 flops). Deterministic: the same F always gives the same factors, so a factorization
    /// can be rebuilt bit for bit from F alone.
    fn new(f: &Matrix6) -> Result<Self, RiccatiError> {
        let mut cols = [[0.0; 21]; 21];
        for (row, &(i, j)) in UNKNOWNS.iter().enumerate() {
            for k in 0..6 {
                cols[sym_index(k, j)][row] += f[(k, i)];
                cols[sym_index(i, k)][row] += f[(k, j)];
            }
        }
        let mut pivots = [0u8; 21];
        for k in 0..21 {
            let column = &cols[k];
            let mut p = k;
            for i in k + 1..21 {
                if column[i].abs() > column[p].abs() {
                    p = i;
                }
            }
            let pivot = column[p];
            if pivot == 0.0 || !pivot.is_finite() {
                return Err(RiccatiError::Singular);
            }
            pivots[k] = p as u8;
            if p != k {
                for column in cols.iter_mut() {
                    column.swap(k, p);
                }
            }
            let (left, right) = cols.split_at_mut(k + 1);
            let multipliers = &mut left[k];
            let inv = 1.0 / pivot;
            for l in multipliers[k + 1..].iter_mut() {
                *l *= inv;
            }
            for column in right.iter_mut() {
                let u = column[k];
                if u != 0.0 {
                    for (c, l) in column[k + 1..].iter_mut().zip(&multipliers[k + 1..]) {
                        *c -= l * u;
                    }
                }
            }
        }
        Ok(LyapunovLu { cols, pivots })
    }

    /// The symmetric X with Fᵀ X + X F + W = 0 (W symmetric): two triangular solves.
    fn solve(&self, w: &Matrix6) -> Result<Matrix6, RiccatiError> {
        let x = self.solve_unknowns(UNKNOWNS.map(|(i, j)| -w[(i, j)]));
        if !x.iter().all(|v| v.is_finite()) {
            return Err(RiccatiError::Singular);
        }
        Ok(Matrix6::from_fn(|i, j| x[sym_index(i, j)]))
    }

    /// The operator's inverse, by columns: the triangular solves with all 21 unit right-hand
    /// sides at once, as row operations on the 21×21 block (regular axpys of length 21).
    fn inverse(&self) -> [[f64; 21]; 21] {
        // rows[i][r]: row i of the block, right-hand side r; start from P I.
        let mut rows = [[0.0; 21]; 21];
        let mut perm: [usize; 21] = std::array::from_fn(|i| i);
        for (k, &p) in self.pivots.iter().enumerate() {
            perm.swap(k, p as usize);
        }
        for (row, &r) in rows.iter_mut().zip(&perm) {
            row[r] = 1.0;
        }
        for (j, column) in self.cols.iter().enumerate() {
            let (done, rest) = rows.split_at_mut(j + 1);
            let source = &done[j];
            for (row, &l) in rest.iter_mut().zip(&column[j + 1..]) {
                if l != 0.0 {
                    for (x, s) in row.iter_mut().zip(source) {
                        *x -= l * s;
                    }
                }
            }
        }
        for (j, column) in self.cols.iter().enumerate().rev() {
            let (rest, done) = rows.split_at_mut(j);
            let inv = 1.0 / column[j];
            for x in done[0].iter_mut() {
                *x *= inv;
            }
            let source = &done[0];
            for (row, &u) in rest.iter_mut().zip(&column[..j]) {
                if u != 0.0 {
                    for (x, s) in row.iter_mut().zip(source) {
                        *x -= u * s;
                    }
                }
            }
        }
        std::array::from_fn(|r| std::array::from_fn(|i| rows[i][r]))
    }

    /// The operator's inverse applied to the right-hand side `x` of the 21 unknowns.
    fn solve_unknowns(&self, mut x: [f64; 21]) -> [f64; 21] {
        for (k, &p) in self.pivots.iter().enumerate() {
            x.swap(k, p as usize);
        }
        for (j, column) in self.cols.iter().enumerate() {
            let (done, rest) = x.split_at_mut(j + 1);
            let xj = done[j];
            for (x, l) in rest.iter_mut().zip(&column[j + 1..]) {
                *x -= l * xj;
            }
        }
        for (j, column) in self.cols.iter().enumerate().rev() {
            let (rest, done) = x.split_at_mut(j);
            let xj = done[0] / column[j];
            done[0] = xj;
            for (x, u) in rest.iter_mut().zip(&column[..j]) {
                *x -= u * xj;
            }
        }
        x
    }
}

/// Solves Fᵀ X + X F + W = 0 for symmetric X (W symmetric), by its 21 unknowns.
pub fn lyapunov(f: &Matrix6, w: &Matrix6) -> Result<Matrix6, RiccatiError> {
    LyapunovLu::new(f)?.solve(w)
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

/// The Riccati residual matrix Aᵀ P + P A − P G P + Q.
fn residual_matrix(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6) -> Matrix6 {
    let atp = a.transpose() * p;
    let r = atp + atp.transpose() - p * g * p + q;
    (r + r.transpose()) * 0.5
}

/// The indices of G's nonzero columns and rows: the products with G skip the others (the
/// controller's G = B R⁻¹ Bᵀ lives on the three speed rows and columns, the observer's
/// Cᵀ R⁻¹ C on the measured states). Skipping exact zeros changes no result.
struct Support {
    cols: [usize; 6],
    n_cols: usize,
    rows: [usize; 6],
    n_rows: usize,
}

impl Support {
    fn of(g: &Matrix6) -> Self {
        let mut support = Support {
            cols: [0; 6],
            n_cols: 0,
            rows: [0; 6],
            n_rows: 0,
        };
        for k in 0..6 {
            if g.column(k).iter().any(|x| *x != 0.0) {
                support.cols[support.n_cols] = k;
                support.n_cols += 1;
            }
            if g.row(k).iter().any(|x| *x != 0.0) {
                support.rows[support.n_rows] = k;
                support.n_rows += 1;
            }
        }
        support
    }
}

/// X Y summing only over the inner indices `ks` (the others contribute exact zeros).
fn mul_over(x: &Matrix6, y: &Matrix6, ks: &[usize]) -> Matrix6 {
    let (x, y) = (&x.data.0, &y.data.0);
    let mut out = [[0.0; 6]; 6];
    for (out, y) in out.iter_mut().zip(y) {
        for &k in ks {
            let ykj = y[k];
            for (o, xik) in out.iter_mut().zip(&x[k]) {
                *o += xik * ykj;
            }
        }
    }
    Matrix6::from_data(nalgebra::ArrayStorage(out))
}

/// One evaluation of the Riccati residual at P, for a chord step.
struct Evaluation {
    /// The right-hand side of the correction: −Res(P), symmetrized, on the 21 unknowns.
    rhs: [f64; 21],
    /// The relative residual (the measure of [`residual`]).
    relative: f64,
    pgp: Matrix6,
}

fn evaluate(a: &Matrix6, g: &Matrix6, q: &Matrix6, p: &Matrix6, support: &Support) -> Evaluation {
    let atp = a.tr_mul(p);
    let gp = mul_over(g, p, &support.cols[..support.n_cols]);
    let pgp = mul_over(p, &gp, &support.rows[..support.n_rows]);
    let res = atp + atp.transpose() - pgp + q;
    let scale = q.norm() + 2.0 * atp.norm() + pgp.norm();
    let relative = if scale == 0.0 {
        res.norm()
    } else {
        res.norm() / scale
    };
    Evaluation {
        rhs: UNKNOWNS.map(|(i, j)| -0.5 * (res[(i, j)] + res[(j, i)])),
        relative,
        pgp,
    }
}

/// A closed-loop matrix F and the inverse of its Lyapunov operator X ↦ Fᵀ X + X F: the
/// Jacobian of the Riccati map at a P with A − G P = F, frozen by the chord method and kept
/// from one solve of a sequence to the next. The inverse is formed explicitly, from the LU
/// factors, because it is applied many times: a chord correction is then one 21×21
/// matrix-vector product (its rounding only perturbs the contraction factor, not the accuracy
/// reached, which the residual evaluation sets). Serialized as F alone; deserializing
/// refactors F, which reproduces the inverse bit for bit (see [`LyapunovLu::new`]).
#[derive(Clone, Copy)]
struct Chord {
    f: Matrix6,
    /// Columns of the inverse operator on the 21 unknowns.
    inverse: [[f64; 21]; 21],
}

impl Chord {
    fn new(f: Matrix6) -> Result<Self, RiccatiError> {
        Chord::from_lu(f, &LyapunovLu::new(&f)?)
    }

    /// From the factors of the operator of `f`.
    fn from_lu(f: Matrix6, lu: &LyapunovLu) -> Result<Self, RiccatiError> {
        let inverse = lu.inverse();
        if !inverse.iter().flatten().all(|v| v.is_finite()) {
            return Err(RiccatiError::Singular);
        }
        Ok(Chord { f, inverse })
    }

    /// The symmetric Δ with F₀ᵀ Δ + Δ F₀ = B, B given by its 21 unknowns `rhs`.
    fn solve(&self, rhs: &[f64; 21]) -> Matrix6 {
        let mut x = [0.0; 21];
        for (column, b) in self.inverse.iter().zip(rhs) {
            for (x, m) in x.iter_mut().zip(column) {
                *x += m * b;
            }
        }
        Matrix6::from_fn(|i, j| x[sym_index(i, j)])
    }
}

impl PartialEq for Chord {
    /// The factors are a function of F.
    fn eq(&self, other: &Self) -> bool {
        self.f == other.f
    }
}

impl std::fmt::Debug for Chord {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chord")
            .field("f", &self.f)
            .finish_non_exhaustive()
    }
}

impl serde::Serialize for Chord {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.f.serialize(serializer)
    }
}

impl<'de> serde::Deserialize<'de> for Chord {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let f = Matrix6::deserialize(deserializer)?;
        Chord::new(f).map_err(serde::de::Error::custom)
    }
}

/// A closed-loop matrix and the LU factors of its Lyapunov operator.
type Factored = (Matrix6, LyapunovLu);

/// Newton–Kleinman from `p`, which must be stabilizing, in defect-correction form: each step
/// solves (A − G Pₖ)ᵀ Δ + Δ (A − G Pₖ) + Res(Pₖ) = 0 and sets Pₖ₊₁ = Pₖ + Δ. Solving for the
/// small correction rather than for Pₖ₊₁ itself keeps the Lyapunov solver's rounding relative to
/// Δ, which matters for the badly conditioned torque-mode problems. Stops when the correction no
/// longer shrinks (round-off reached). Returns P, its residual, the number of steps and the
/// closed loop and factors of the last step (for later chord steps).
fn newton(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    mut p: Matrix6,
    max_steps: u32,
) -> Result<(Matrix6, f64, u32, Option<Factored>), RiccatiError> {
    let mut steps = 0;
    let mut last_change = f64::INFINITY;
    let mut kept = None;
    while steps < max_steps {
        let f = a - g * p;
        let lu = LyapunovLu::new(&f)?;
        let delta = lu.solve(&residual_matrix(a, g, q, &p))?;
        kept = Some((f, lu));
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
    Ok((p, residual(a, g, q, &p), steps, kept))
}

/// The chord method (simplified Newton; Kelley 1995, §5.4; for the CARE, the "frozen Jacobian"
/// variant of Newton–Kleinman): from `p`, corrections Δ with F₀ᵀ Δ + Δ F₀ + Res(Pₖ) = 0 for the
/// fixed F₀ of `chord`, whose factorization is reused, so a step costs one residual and two
/// triangular solves of order 21 instead of building and factoring a new operator. Converges
/// linearly, at a rate of about ‖F − F₀‖ relative to the distance of the closed loop from
/// instability, which along an SDRE sequence is small. Stops at the relative residual
/// `CHORD_TARGET`, or when the residual no longer shrinks fast enough; returns P, its relative
/// residual, P G P, the number of corrections and the last contraction factor, or None if it
/// did not reach `CHORD_ACCEPT`.
fn chord(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    chord: &Chord,
    mut p: Matrix6,
) -> Option<(Matrix6, f64, Matrix6, u32, f64)> {
    let support = Support::of(g);
    let mut last = f64::INFINITY;
    let mut rate: f64 = 0.0;
    let mut best: Option<(Matrix6, Evaluation, u32)> = None;
    for steps in 0..=MAX_CHORD {
        let e = evaluate(a, g, q, &p, &support);
        let relative = e.relative;
        if !relative.is_finite() {
            break;
        }
        if last > CHORD_RATE_FLOOR {
            // Contraction of a correction well above round-off: the quality of F₀.
            rate = rate.max(relative / last);
        }
        if relative >= last * CHORD_STALL {
            // Contracting too slowly, or diverging: round-off reached, or F too far from F₀.
            break;
        }
        let done = relative <= CHORD_TARGET || steps == MAX_CHORD;
        let delta = (!done).then(|| chord.solve(&e.rhs));
        best = Some((p, e, steps));
        let Some(delta) = delta else {
            break;
        };
        last = relative;
        // Δ is symmetric by construction (it is built from the 21 unknowns).
        p += delta;
    }
    let (p, e, steps) = best?;
    (e.relative <= CHORD_ACCEPT).then_some((p, e.relative, e.pgp, steps, rate))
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
    cold(a, g, q).map(|(s, _)| s)
}

fn cold(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
) -> Result<(Solution, Option<Factored>), RiccatiError> {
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
    let (p, residual, newton_steps, kept) = newton(a, g, q, p, MAX_NEWTON_COLD)?;
    Ok((finish(a, g, q, p, residual, newton_steps, false)?, kept))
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
        chord_steps: 0,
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
    warm(a, g, q, p0).map(|(s, _)| s)
}

fn warm(
    a: &Matrix6,
    g: &Matrix6,
    q: &Matrix6,
    p0: &Matrix6,
) -> Result<(Solution, Option<Factored>), RiccatiError> {
    if !(all_finite(a) && all_finite(g) && all_finite(q)) {
        return Err(RiccatiError::NonFinite);
    }
    if !is_stabilizing(a, g, q, p0) {
        return Err(RiccatiError::NoStabilizingSolution);
    }
    let (p, residual, steps, kept) = newton(a, g, q, *p0, MAX_NEWTON_WARM)?;
    Ok((finish(a, g, q, p, residual, steps, true)?, kept))
}

/// The memory of an SDRE sequence for the next solve: the last three solutions, and the
/// factored Lyapunov operator the chord method reuses (serialized as its closed-loop matrix,
/// refactored on deserialization, so a restored sequence continues bit for bit).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    last: Option<Matrix6>,
    before: Option<Matrix6>,
    earlier: Option<Matrix6>,
    chord: Option<Chord>,
}

impl History {
    pub fn last(&self) -> Option<&Matrix6> {
        self.last.as_ref()
    }

    pub fn push(&mut self, p: Matrix6) {
        self.earlier = self.before;
        self.before = self.last.replace(p);
    }

    /// Makes `self` equal to `source` without copying the kept factorization (3.8 kB) when
    /// `self` already holds the same one (same F bit for bit, hence the same factors). The
    /// controller FMU brings its working gain state back to the committed one after every
    /// update, and the factorization changes only when it is refreshed.
    pub fn assign_from(&mut self, source: &History) {
        let History {
            last,
            before,
            earlier,
            chord,
        } = source;
        (self.last, self.before, self.earlier) = (*last, *before, *earlier);
        let same = |a: &Chord, b: &Chord| {
            a.f.iter()
                .zip(b.f.iter())
                .all(|(x, y)| x.to_bits() == y.to_bits())
        };
        match (&self.chord, chord) {
            (Some(mine), Some(theirs)) if same(mine, theirs) => {}
            _ => self.chord = *chord,
        }
    }

    /// Whether a factorization for chord steps is kept.
    pub fn has_factorization(&self) -> bool {
        self.chord.is_some()
    }

    /// Solves the next equation of the sequence. The first guess is the quadratic extrapolation
    /// 3Pₖ − 3Pₖ₋₁ + Pₖ₋₂ (its error is third order in the step), else the linear 2Pₖ − Pₖ₋₁,
    /// else Pₖ. From it:
    ///
    /// 1. chord steps with the kept factorization, if any (see the module documentation); the result must
    ///    reach the relative residual `CHORD_ACCEPT` and be stabilizing. If they contracted
    ///    slower than `REFACTOR_RATE`, the operator of the new closed loop A − G P is factored
    ///    and kept for the next solve;
    /// 2. else Newton–Kleinman from the guess, then from Pₖ, then the cold start, as before
    ///    the chord method; the factorization of the last Newton step is kept.
    ///
    /// The solution is not recorded: call `push`. Only the kept factorization changes here.
    pub fn solve(
        &mut self,
        a: &Matrix6,
        g: &Matrix6,
        q: &Matrix6,
    ) -> Result<Solution, RiccatiError> {
        if !(all_finite(a) && all_finite(g) && all_finite(q)) {
            return Err(RiccatiError::NonFinite);
        }
        let guess = match (&self.last, &self.before, &self.earlier) {
            (Some(last), Some(before), Some(earlier)) => Some((last - before) * 3.0 + earlier),
            (Some(last), Some(before), _) => Some(last * 2.0 - before),
            (Some(last), None, _) => Some(*last),
            _ => None,
        };
        if let (Some(p0), Some(kept)) = (&guess, &self.chord) {
            if let Some((p, residual, pgp, chord_steps, rate)) = chord(a, g, q, kept, *p0) {
                if stabilizing(a, g, q, &p, &pgp) {
                    if rate > REFACTOR_RATE {
                        if let Ok(fresh) = Chord::new(a - g * p) {
                            self.chord = Some(fresh);
                        }
                    }
                    return Ok(Solution {
                        p,
                        residual,
                        newton_steps: 0,
                        chord_steps,
                        warm: true,
                    });
                }
            }
        }
        let mut attempt = |p0: &Matrix6| match warm(a, g, q, p0) {
            Ok((s, kept)) if s.residual <= 1e-12 => {
                keep(&mut self.chord, kept);
                Some(s)
            }
            _ => None,
        };
        if let Some(p0) = &guess {
            if let Some(s) = attempt(p0) {
                return Ok(s);
            }
        }
        if let (Some(last), Some(_)) = (&self.last, &self.before) {
            if let Some(s) = attempt(last) {
                return Ok(s);
            }
        }
        let (s, kept) = cold(a, g, q)?;
        keep(&mut self.chord, kept);
        Ok(s)
    }
}

/// Keeps the last factorization of a Newton–Kleinman solve for the chord steps of the next.
fn keep(slot: &mut Option<Chord>, factored: Option<Factored>) {
    if let Some((f, lu)) = factored {
        if let Ok(chord) = Chord::from_lu(f, &lu) {
            *slot = Some(chord);
        }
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

    /// The arm's SDRE problems along the Table 5 set 4 quintic every `h` seconds from 0 to
    /// 2.5 s: the controller's tracking-error SDC (torque or motor mode, Table 5 weights).
    fn sequence(motors: bool, h: f64) -> Vec<(Matrix6, Matrix6)> {
        use crate::sdc::{on_speeds, tracking_error_sdc};
        use crate::trajectory::Quintic;
        use arm_model::arm::ArmDynamics;
        use arm_model::params::PlantParams;
        use nalgebra::{Matrix3, Vector3};
        let params = PlantParams::default();
        let dynamics = if motors {
            ArmDynamics::with_motors(&params.arm, &params.motors)
        } else {
            ArmDynamics::bare(&params.arm)
        };
        let traj = Quintic::rest_to_rest(0.0, 2.0, [0.0; 3], [std::f64::consts::FRAC_PI_6; 3]);
        let r_inv = Matrix3::from_diagonal(&Vector3::repeat(1.0 / 0.05));
        (0..=(2.5 / h).round() as usize)
            .map(|k| {
                let r = traj.at(k as f64 * h);
                let (a, m_inv) = tracking_error_sdc(&dynamics, &r.q, &r.qd).unwrap();
                (a, on_speeds(&(m_inv * r_inv * m_inv)))
            })
            .collect()
    }

    /// The history after solving (and recording) each problem in turn.
    fn solved_along(problems: &[(Matrix6, Matrix6)], q: &Matrix6) -> History {
        let mut history = History::default();
        for (a, g) in problems {
            let s = history.solve(a, g, q).unwrap();
            history.push(s.p);
        }
        history
    }

    fn table5_q() -> Matrix6 {
        Matrix6::from_diagonal(&[2000.0, 1.0, 315.0, 1.0, 215.0, 1.0].into())
    }

    #[test]
    fn chord_steps_solve_the_sdre_sequence() {
        let q = table5_q();
        for motors in [false, true] {
            let mut history = History::default();
            let (mut chord_solves, mut refactors, mut worst) = (0, 0, 0.0f64);
            let mut corrections = 0;
            let problems = sequence(motors, 1e-3);
            for (k, (a, g)) in problems.iter().enumerate() {
                let kept = history.chord.map(|c| c.f);
                let s = history.solve(a, g, &q).unwrap();
                if k > 0 {
                    // From the second solve on, a factorization is kept and the chord steps
                    // solve the equation: no Newton step, at most MAX_CHORD corrections.
                    assert_eq!((s.newton_steps, s.warm), (0, true), "step {k}");
                    assert!(s.chord_steps <= MAX_CHORD);
                    chord_solves += 1;
                    corrections += s.chord_steps;
                    if kept != history.chord.map(|c| c.f) {
                        refactors += 1;
                    }
                }
                // The residual bound, and the residual reported is P's.
                assert!(s.residual <= CHORD_ACCEPT, "step {k}: {:e}", s.residual);
                // Recomputed with full products: the same residual up to round-off (the
                // chord's own evaluation skips G's zero blocks), within issue 5's 1e-10.
                let recomputed = residual(a, g, &q, &s.p);
                assert!(recomputed <= 1e-10, "step {k}: {recomputed:e}");
                assert!(
                    (recomputed - s.residual).abs() <= 1e-12,
                    "step {k}: {recomputed:e}"
                );
                assert!(is_stabilizing(a, g, &q, &s.p));
                // The same solution as Newton–Kleinman from the cold start.
                let reference = solve_cold(a, g, &q).unwrap().p;
                let diff = (s.p - reference).norm() / reference.norm();
                assert!(diff <= 1e-11, "step {k}: {diff:e}");
                worst = worst.max(s.residual);
                history.push(s.p);
            }
            assert_eq!(chord_solves, problems.len() - 1);
            // The factorization is renewed now and then, not at every step.
            assert!(
                refactors > 0 && refactors * 10 < chord_solves,
                "{refactors}"
            );
            println!(
                "motors {motors}: {:.2} corrections per solve, {refactors} refactorizations, worst residual {worst:.1e}",
                f64::from(corrections) / chord_solves as f64
            );
        }
    }

    #[test]
    fn a_jump_in_a_falls_back_to_newton_and_renews_the_factorization() {
        let q = table5_q();
        let problems = sequence(true, 1e-3);
        let mut history = solved_along(&problems[..1000], &q);
        // Far from the factored closed loop: A with three times the damping, G halved.
        let (a, g) = problems[1000];
        let a_far = Matrix6::from_fn(|i, j| {
            if i % 2 == 1 {
                3.0 * a[(i, j)]
            } else {
                a[(i, j)]
            }
        });
        let g_far = g * 0.5;
        let kept = history.chord.unwrap().f;
        let s = history.solve(&a_far, &g_far, &q).unwrap();
        assert!(
            s.newton_steps > 0,
            "the chord steps should not converge here"
        );
        assert!(s.residual <= 1e-12 && is_stabilizing(&a_far, &g_far, &q, &s.p));
        let reference = solve_cold(&a_far, &g_far, &q).unwrap().p;
        assert!((s.p - reference).norm() <= 1e-11 * reference.norm());
        // The Newton solve left its factorization: the same problem again (once the
        // extrapolation has forgotten the jump) takes chord steps.
        assert_ne!(history.chord.unwrap().f, kept);
        for _ in 0..3 {
            history.push(s.p);
        }
        let again = history.solve(&a_far, &g_far, &q).unwrap();
        assert_eq!(again.newton_steps, 0);
        assert!(again.residual <= 1e-12);
    }

    #[test]
    fn a_restored_history_continues_bit_for_bit() {
        let q = table5_q();
        let problems = sequence(false, 1e-3);
        let mut history = solved_along(&problems[..500], &q);
        // postcard, as the FMU states (fixed little-endian floats).
        let bytes = postcard::to_stdvec(&history).unwrap();
        let mut restored: History = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(restored, history);
        for (a, g) in &problems[500..600] {
            let s = history.solve(a, g, &q).unwrap();
            let r = restored.solve(a, g, &q).unwrap();
            assert_eq!(s, r);
            history.push(s.p);
            restored.push(r.p);
        }
        assert_eq!(
            restored.chord.unwrap().inverse,
            history.chord.unwrap().inverse
        );
    }

    #[test]
    fn assign_from_makes_an_equal_history() {
        // Along a sequence with refactorizations, a working copy brought back to the committed
        // history by assign_from solves exactly as the committed one does.
        let q = table5_q();
        let (mut committed, mut working) = (History::default(), History::default());
        let mut refreshed = 0;
        for (a, g) in &sequence(false, 1e-3) {
            working.assign_from(&committed);
            assert_eq!(working, committed);
            assert_eq!(
                working.chord.map(|c| c.inverse),
                committed.chord.map(|c| c.inverse)
            );
            let kept = committed.chord.map(|c| c.f);
            let s = working.solve(a, g, &q).unwrap();
            working.push(s.p);
            refreshed += usize::from(working.chord.map(|c| c.f) != kept);
            committed.assign_from(&working);
        }
        assert!(
            refreshed >= 2,
            "{refreshed} refactorizations: the test needs some"
        );
    }
}
