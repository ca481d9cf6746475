//! The matrix sign function of a 12×12 Hamiltonian, the CARE's cold start: sign(H) by the
//! Newton iteration Z ← (Z/c + c Z⁻¹)/2 with Byers' determinant scaling c = |det Z|^(1/12)
//! (Byers 1987; the method of Drake's CARE). The stable invariant subspace of H, from which P
//! follows, is the null space of sign(H) + I.

use super::RiccatiError;
use nalgebra::SMatrix;

const MAX_SIGN_ITERATIONS: usize = 100;

/// sign(H) by the scaled Newton iteration.
pub fn sign(h: &SMatrix<f64, 12, 12>) -> Result<SMatrix<f64, 12, 12>, RiccatiError> {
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
