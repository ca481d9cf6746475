//! Linear operators on symmetric 6×6 matrices, as 21×21 systems in the unknowns of the upper
//! triangle: the Lyapunov operator X ↦ Fᵀ X + X F (the Jacobian of the continuous Riccati map)
//! and the Stein operator X ↦ Fᵀ X F − X (the Jacobian of the discrete one), their LU factors,
//! and the explicit inverse the chord method applies many times.
//!
//! Written here rather than taken from nalgebra's dynamic LU because the 21×21 factors live on
//! the stack (no allocation on the FMU's step) and are laid out by columns, so that the
//! elimination and the triangular solves run as contiguous axpy updates.

use super::{Matrix6, RiccatiError};

/// Position of x_ij (i ≤ j) among the 21 unknowns of a symmetric 6×6 matrix.
pub(crate) const fn sym_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    // Rows before row i hold 6 + 5 + … + (7 − i) unknowns.
    6 * i - i * i.saturating_sub(1) / 2 + j - i
}

/// The (i, j) of each of the 21 unknowns, i ≤ j (the inverse of [`sym_index`]).
pub(crate) const UNKNOWNS: [(usize, usize); 21] = {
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

/// The symmetric matrix of 21 unknowns.
pub(crate) fn from_unknowns(x: &[f64; 21]) -> Matrix6 {
    Matrix6::from_fn(|i, j| x[sym_index(i, j)])
}

/// The LU factors, with partial pivoting, of a 21×21 operator on symmetric X (built by the
/// equations, used by the shared Newton and chord steps). Stored by
/// columns (`cols[j][i]` is entry (i, j)): the unit lower triangle L below the diagonal, U on
/// and above it.
#[derive(Clone, Copy)]
pub struct SymmetricLu {
    cols: [[f64; 21]; 21],
    /// Row k was swapped with row `pivots[k]` ≥ k at elimination step k.
    pivots: [u8; 21],
}

impl SymmetricLu {
    /// The Lyapunov operator X ↦ Fᵀ X + X F, factored (~6 200 flops).
    pub(crate) fn lyapunov(f: &Matrix6) -> Result<Self, RiccatiError> {
        let mut cols = [[0.0; 21]; 21];
        // Row (i, j): (Fᵀ X + X F)_ij = Σ_k F_ki X_kj + Σ_k X_ik F_kj.
        for (row, &(i, j)) in UNKNOWNS.iter().enumerate() {
            for k in 0..6 {
                cols[sym_index(k, j)][row] += f[(k, i)];
                cols[sym_index(i, k)][row] += f[(k, j)];
            }
        }
        Self::factor(cols)
    }

    /// The Stein operator X ↦ Fᵀ X F − X, factored.
    pub(crate) fn stein(f: &Matrix6) -> Result<Self, RiccatiError> {
        let mut cols = [[0.0; 21]; 21];
        // Row (i, j): (Fᵀ X F)_ij − X_ij = Σ_k Σ_l F_ki X_kl F_lj − X_ij.
        for (row, &(i, j)) in UNKNOWNS.iter().enumerate() {
            for k in 0..6 {
                let fki = f[(k, i)];
                for l in 0..6 {
                    cols[sym_index(k, l)][row] += fki * f[(l, j)];
                }
            }
            cols[row][row] -= 1.0;
        }
        Self::factor(cols)
    }

    /// Gaussian elimination with partial pivoting. Deterministic: the same operator always
    /// gives the same factors, so a factorization can be rebuilt bit for bit from F alone.
    fn factor(mut cols: [[f64; 21]; 21]) -> Result<Self, RiccatiError> {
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
        Ok(SymmetricLu { cols, pivots })
    }

    /// The symmetric X with Op(X) + W = 0 (W symmetric): two triangular solves.
    pub(crate) fn solve(&self, w: &Matrix6) -> Result<Matrix6, RiccatiError> {
        let x = self.solve_unknowns(UNKNOWNS.map(|(i, j)| -w[(i, j)]));
        if !x.iter().all(|v| v.is_finite()) {
            return Err(RiccatiError::Singular);
        }
        Ok(from_unknowns(&x))
    }

    /// The operator's inverse, by columns: the triangular solves with all 21 unit right-hand
    /// sides at once, as row operations on the 21×21 block (regular axpys of length 21).
    pub(crate) fn inverse(&self) -> [[f64; 21]; 21] {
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
    SymmetricLu::lyapunov(f)?.solve(w)
}

/// Solves Fᵀ X F − X + W = 0 for symmetric X (W symmetric), by its 21 unknowns.
pub fn stein(f: &Matrix6, w: &Matrix6) -> Result<Matrix6, RiccatiError> {
    SymmetricLu::stein(f)?.solve(w)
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

    fn test_matrices(diagonal: f64) -> (Matrix6, Matrix6) {
        let f = Matrix6::from_fn(|i, j| {
            if i == j {
                diagonal - 0.1 * i as f64
            } else {
                0.03 * ((i * 7 + j * 3) % 5) as f64 - 0.06
            }
        });
        let w = Matrix6::from_fn(|i, j| 1.0 / (1.0 + i as f64 + j as f64));
        (f, w)
    }

    #[test]
    fn lyapunov_solves_its_equation() {
        let (f, w) = test_matrices(-2.0);
        let x = lyapunov(&f, &w).unwrap();
        let r = f.transpose() * x + x * f + w;
        assert!(r.norm() < 1e-13, "{}", r.norm());
    }

    #[test]
    fn stein_solves_its_equation() {
        // A Schur-stable F (spectral radius below 1): the Stein operator is invertible.
        let (f, w) = test_matrices(0.9);
        let x = stein(&f, &w).unwrap();
        let r = f.transpose() * x * f - x + w;
        assert!(r.norm() < 1e-12, "{}", r.norm());
        // The inverse by columns applied to W agrees with the triangular solves.
        let lu = SymmetricLu::stein(&f).unwrap();
        let inv = lu.inverse();
        let rhs = UNKNOWNS.map(|(i, j)| -w[(i, j)]);
        let mut y = [0.0; 21];
        for (column, b) in inv.iter().zip(&rhs) {
            for (y, m) in y.iter_mut().zip(column) {
                *y += m * b;
            }
        }
        assert!((from_unknowns(&y) - x).norm() < 1e-12 * x.norm());
    }
}
