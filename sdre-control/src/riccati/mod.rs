//! Algebraic Riccati equations of size 6, continuous and discrete, tuned for SDRE sequences.
//!
//! - [`continuous`]: the CARE Aᵀ P + P A − P G P + Q = 0 (the continuous-time design, docs/model.md
//!   §7–8); cold start by the matrix sign function ([`sign`]), Newton–Kleinman refinement.
//! - [`discrete`]: the DARE P = Aᵀ P (I + G P)⁻¹ A + Q (the sampled-data design,
//!   docs/model.md §10); cold start by structure-preserving doubling, Newton–Hewer refinement.
//! - [`symmetric`]: the 21×21 Lyapunov and Stein operators on symmetric matrices, whose
//!   factors both Newton methods and the chord method use.
//! - [`history`]: the memory of an SDRE sequence (the last solutions and a kept factorization),
//!   which turns most solves into a few chord steps; generic over the [`Equation`].
//!
//! Both equations take G (B R⁻¹ Bᵀ for the controller, Cᵀ R⁻¹ C for the observer's dual
//! problem with Aᵀ) instead of (B, R), so the solvers do not depend on the number of inputs or
//! outputs. Everything is on statically sized matrices and arrays: no allocation.
//!
//! Why it is written here: no well-kept Rust crate offers a CARE or DARE that fits.
//! `scirs2-linalg` has solvers on heap-allocated `ndarray` matrices with a large dependency
//! tree and no warm start, and the `control-sys`-style crates have none; SLICOT (SB02MD) would
//! need Fortran at build time.
//!
//! Errors are typed ([`RiccatiError`]); the solvers never return NaN. Every solution carries
//! its relative residual (each module defines its own).

pub mod continuous;
pub mod discrete;
pub mod history;
pub mod sign;
pub mod symmetric;

use nalgebra::SMatrix;

pub use continuous::{is_stabilizing, residual, solve, solve_cold, solve_warm};
pub use history::Equation;
pub use symmetric::{lyapunov, stein};

pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The memory of a CARE sequence (the continuous design's).
pub type History = history::History<continuous::Continuous>;

/// Why no stabilizing solution was returned.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RiccatiError {
    /// A, G or Q contain NaN or infinite entries.
    NonFinite,
    /// The Hamiltonian (or symplectic pencil) has eigenvalues on, or numerically at, the
    /// stability boundary, so there is no stabilizing solution: (A, B) not stabilizable or
    /// (Q, A) not detectable.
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
    /// Relative residual (see the equation's module).
    pub residual: f64,
    /// Newton steps taken (Newton–Kleinman or Newton–Hewer).
    pub newton_steps: u32,
    /// Chord corrections taken with a kept factorization (History::solve only).
    pub chord_steps: u32,
    /// Whether the warm start from the previous solution succeeded.
    pub warm: bool,
}

fn all_finite(m: &Matrix6) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// The indices of G's nonzero columns and rows: the products with G skip the others (the
/// controller's G = B R⁻¹ Bᵀ lives on the three speed rows and columns, the observer's
/// Cᵀ R⁻¹ C on the measured states). Skipping exact zeros changes no result.
pub(crate) struct Support {
    pub(crate) cols: [usize; 6],
    pub(crate) n_cols: usize,
    pub(crate) rows: [usize; 6],
    pub(crate) n_rows: usize,
}

impl Support {
    pub(crate) fn of(g: &Matrix6) -> Self {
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
pub(crate) fn mul_over(x: &Matrix6, y: &Matrix6, ks: &[usize]) -> Matrix6 {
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
