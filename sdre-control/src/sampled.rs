//! The zero-order-hold discretization of the sampled-data design (docs/model.md §10): the
//! exponential e^{A h} of the observer's SDC, and the hold integrals of the controller's error
//! SDC, whose block structure A = [[0, I], [0, V]], B = [[0], [M⁻¹]] gives the exponential of
//! [[A, B], [0, 0]] h in closed form from three functions of the 3×3 block V:
//!
//! ```text
//! A_d = [[I, f₁], [0, f₀]],  B_d = [[f₂ M⁻¹], [f₁ M⁻¹]],
//! f₀ = e^{V h},  f₁ = ∫₀ʰ e^{V s} ds,  f₂ = ∫₀ʰ ∫₀ˢ e^{V r} dr ds,
//! ```
//!
//! which costs a few 3×3 products where the 9×9 block exponential would cost hundreds of
//! 9×9 ones. Both use scaling and squaring with a Taylor series: for ‖Y‖₁ ≤ 1/4 the series of
//! order 13 is exact to below 1e-17 relative, and the doubling formulas
//! f₀(2t) = f₀(t)², f₁(2t) = (I + f₀(t)) f₁(t), f₂(2t) = (I + f₀(t)) f₂(t) + t f₁(t)
//! carry it back to h. The tests compare both with nalgebra's Padé exponential of the full
//! block matrix.

use crate::riccati::Matrix6;
use crate::sdc::{assemble_blocks, assemble_input, tracking_error_blocks, InputMatrix};
use arm_model::arm::ArmDynamics;
use nalgebra::{Matrix3, SMatrix, Vector3};

/// Largest ‖Y‖₁ of the scaled matrix at which the Taylor series is used.
const SCALED_NORM: f64 = 0.25;
/// Terms of the Taylor series: 0.25¹⁴/14! ≈ 4e-20.
const TAYLOR_ORDER: usize = 13;

/// The number of halvings that bring ‖Z‖₁ to at most `SCALED_NORM`.
fn halvings<const K: usize>(z: &SMatrix<f64, K, K>) -> i32 {
    let norm = z.lp_norm(1);
    if norm > SCALED_NORM {
        (norm / SCALED_NORM).log2().ceil() as i32
    } else {
        0
    }
}

/// (f₀, f₁, f₂) = (e^{V h}, ∫₀ʰ e^{V s} ds, ∫₀ʰ ∫₀ˢ e^{V r} dr ds) for a K×K block V.
pub fn hold_integrals<const K: usize>(
    v: &SMatrix<f64, K, K>,
    h: f64,
) -> (SMatrix<f64, K, K>, SMatrix<f64, K, K>, SMatrix<f64, K, K>) {
    let s = halvings(&(v * h));
    let t = h / 2f64.powi(s);
    let y = v * t;
    let id = SMatrix::<f64, K, K>::identity();
    // φ₂(Y) = Σ Yⁿ/(n+2)! by Horner; φ₁ = I + Y φ₂; φ₀ = I + Y φ₁.
    let mut phi2 = id / factorial(TAYLOR_ORDER + 2);
    for n in (0..TAYLOR_ORDER).rev() {
        phi2 = id / factorial(n + 2) + y * phi2;
    }
    let phi1 = id + y * phi2;
    let (mut f0, mut f1, mut f2) = (id + y * phi1, phi1 * t, phi2 * (t * t));
    let mut t = t;
    for _ in 0..s {
        let grow = id + f0;
        f2 = grow * f2 + f1 * t;
        f1 = grow * f1;
        f0 = f0 * f0;
        t *= 2.0;
    }
    (f0, f1, f2)
}

/// e^{A h} by scaling and squaring: the Taylor polynomial of the lowest degree whose remainder
/// bound ‖Y‖₁ⁿ⁺¹/(n + 1)! is below 2⁻⁵⁶ (at most `TAYLOR_ORDER`), evaluated by the
/// Paterson–Stockmeyer scheme in Y⁴: five or six matrix products instead of the degree's, which
/// matters for the observer's 6×6 A at every gain update.
pub fn exponential<const K: usize>(a: &SMatrix<f64, K, K>, h: f64) -> SMatrix<f64, K, K> {
    let s = halvings(&(a * h));
    let y = a * (h / 2f64.powi(s));
    let theta = y.lp_norm(1);
    let mut degree = 4;
    let mut remainder = theta.powi(5) / 120.0;
    while degree < TAYLOR_ORDER && remainder > f64::EPSILON / 512.0 {
        degree += 1;
        remainder *= theta / (degree + 1) as f64;
    }
    let id = SMatrix::<f64, K, K>::identity();
    let y2 = y * y;
    let y3 = y2 * y;
    let y4 = y2 * y2;
    let powers = [id, y, y2, y3];
    // Coefficients 1/j!, j = 0..=degree, in chunks of four: e = B₀ + Y⁴ (B₁ + Y⁴ (B₂ + …)).
    let coefficient = |j: usize| if j <= degree { 1.0 / factorial(j) } else { 0.0 };
    let chunk = |i: usize| {
        powers
            .iter()
            .enumerate()
            .fold(SMatrix::<f64, K, K>::zeros(), |sum, (l, m)| {
                sum + m * coefficient(4 * i + l)
            })
    };
    let chunks = degree / 4 + 1;
    let mut e = chunk(chunks - 1);
    for i in (0..chunks - 1).rev() {
        e = chunk(i) + y4 * e;
    }
    for _ in 0..s {
        e = e * e;
    }
    e
}

/// The zero-order-hold pair (A_d, B_d) of the tracking-error SDC at (q, q̇) for the step h
/// (module documentation), with the back-EMF damping in V when `back_emf` is given.
pub fn tracking_error_pair(
    dynamics: &ArmDynamics,
    back_emf: Option<&Vector3<f64>>,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    h: f64,
) -> Option<(Matrix6, InputMatrix)> {
    let (vel, m_inv) = tracking_error_blocks(dynamics, back_emf, q, qd)?;
    Some(pair_from_blocks(&vel, &m_inv, h))
}

/// The zero-order-hold pair of the tracking-error SDC with the velocity block `vel` and M⁻¹
/// `m_inv` ([`tracking_error_blocks`]) for the step h.
pub fn pair_from_blocks(
    vel: &Matrix3<f64>,
    m_inv: &Matrix3<f64>,
    h: f64,
) -> (Matrix6, InputMatrix) {
    let (f0, f1, f2) = hold_integrals(vel, h);
    let a_d = assemble_blocks(&Matrix3::identity(), &f1, &Matrix3::zeros(), &f0);
    (a_d, assemble_input(&(f2 * m_inv), &(f1 * m_inv)))
}

/// (A_d − I)/h, for the rank tests of a discretized pair: a polynomial in A_d, so its Krylov
/// spaces are A_d's, and it is A + O(h), so its columns keep A's scale where A_d's become
/// nearly parallel to the input's as h → 0 (at h = 1e-7 the normalized Krylov columns of A_d
/// differ by about 1e-7, below the rank tolerance).
pub fn rank_test_matrix(a_d: &Matrix6, h: f64) -> Matrix6 {
    (a_d - Matrix6::identity()) / h
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, SMatrix};

    fn relative(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn hold_integrals_match_the_block_exponential() {
        // A non-normal, damped block like the arm's −M⁻¹(C + D), at the steps a tool uses.
        let v = Matrix3::new(
            -900.0, 250.0, -40.0, 310.0, -620.0, 95.0, -30.0, 140.0, -210.0,
        );
        for h in [1e-5, 1e-4, 1e-3, 1e-2, 5e-2] {
            let (f0, f1, f2) = hold_integrals(&v, h);
            // [[0, I, 0], [0, V, I], [0, 0, 0]] h: its exponential's blocks are f₀, f₁, f₂.
            let mut aug = SMatrix::<f64, 9, 9>::zeros();
            aug.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&Matrix3::identity());
            aug.fixed_view_mut::<3, 3>(3, 3).copy_from(&v);
            aug.fixed_view_mut::<3, 3>(3, 6)
                .copy_from(&Matrix3::identity());
            let e = (aug * h).exp();
            let want0 = e.fixed_view::<3, 3>(3, 3).into_owned();
            let want1 = e.fixed_view::<3, 3>(0, 3).into_owned();
            let want2 = e.fixed_view::<3, 3>(0, 6).into_owned();
            assert!(relative(&f0, &want0) < 1e-12, "h {h}: f0");
            assert!(relative(&f1, &want1) < 1e-12, "h {h}: f1");
            assert!(relative(&f2, &want2) < 1e-12, "h {h}: f2");
            // ∫₀ʰ e^{V s} ds V = e^{V h} − I.
            assert!(relative(&(f1 * v), &(f0 - Matrix3::identity())) < 1e-10);
        }
        // h → 0: f₁ → h I, f₂ → h²/2 I.
        let (_, f1, f2) = hold_integrals(&v, 1e-12);
        assert!(relative(&f1, &(Matrix3::identity() * 1e-12)) < 1e-8);
        assert!(relative(&f2, &(Matrix3::identity() * 0.5e-24)) < 1e-8);
    }

    #[test]
    fn exponential_matches_pade() {
        let a = SMatrix::<f64, 6, 6>::from_fn(|i, j| {
            let x = ((3 * i + 5 * j) % 7) as f64 - 3.0;
            if i == j {
                -400.0 + 30.0 * x
            } else {
                45.0 * x
            }
        });
        // Low Taylor degrees (small ‖A h‖), the full degree, and squarings.
        for h in [1e-7, 1e-5, 1e-4, 1e-3, 1e-2] {
            let got = exponential(&a, h);
            let want = (a * h).exp();
            let err = (got - want).norm() / want.norm().max(1e-300);
            assert!(err < 1e-12, "h {h}: {err:e}");
        }
    }
}
