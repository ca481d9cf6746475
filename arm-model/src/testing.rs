//! Checks that every arm model's tests share (compiled for tests only).

use nalgebra::{Matrix3, Vector3};

/// The Christoffel form of C, from M alone by central differences at each state (θ, θ̇):
/// Ṁ − 2C is skew-symmetric, and C θ̇ = Ṁ θ̇ − ½ ∂(θ̇ᵀ M θ̇)/∂θ, Lagrange's equations.
pub(crate) fn assert_christoffel<M, C>(
    mass: M,
    coriolis: C,
    states: &[(Vector3<f64>, Vector3<f64>)],
) where
    M: Fn(&Vector3<f64>) -> Matrix3<f64>,
    C: Fn(&Vector3<f64>, &Vector3<f64>) -> Matrix3<f64>,
{
    let eps = 1e-6;
    let kinetic = |q: &Vector3<f64>, qd: &Vector3<f64>| 0.5 * qd.dot(&(mass(q) * qd));
    for (q, qd) in states {
        let mdot = (mass(&(q + qd * eps)) - mass(&(q - qd * eps))) / (2.0 * eps);
        let c = coriolis(q, qd);
        let n = mdot - 2.0 * c;
        let asymmetry = (n + n.transpose()).norm();
        assert!(
            asymmetry < 1e-7,
            "Ṁ − 2C is not skew: |N + Nᵀ| = {asymmetry}"
        );
        let grad = Vector3::from_fn(|k, _| {
            let e = Vector3::from_fn(|i, _| if i == k { eps } else { 0.0 });
            (kinetic(&(q + e), qd) - kinetic(&(q - e), qd)) / (2.0 * eps)
        });
        let (expected, got) = (mdot * qd - grad, c * qd);
        assert!(
            (expected - got).norm() < 1e-6 * (1.0 + got.norm()),
            "C θ̇ = {got}, Lagrange {expected}"
        );
    }
}
