//! State-dependent coefficient (SDC) matrices of the arm, in the thesis's state order
//! x = [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3] (docs/model.md §1, §7, §8), and the rank tests of thesis steps 2
//! and 8.

use crate::riccati::Matrix6;
use arm_model::arm::ArmDynamics;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

pub type Vector6 = SVector<f64, 6>;
pub type Gain = SMatrix<f64, 3, 6>;
/// The tracking-error SDC's velocity block V = −M⁻¹(C + D [+ D_emf]) and M⁻¹
/// ([`tracking_error_blocks`]).
pub type SdcBlocks = (Matrix3<f64>, Matrix3<f64>);
/// An input matrix B (6 states, 3 inputs) in thesis order.
pub type InputMatrix = SMatrix<f64, 6, 3>;

/// [θ1, θ̇1, θ2, θ̇2, θ3, θ̇3] from angles and speeds.
pub fn thesis_state(q: &Vector3<f64>, qd: &Vector3<f64>) -> Vector6 {
    Vector6::new(q[0], qd[0], q[1], qd[1], q[2], qd[2])
}

/// Angles and speeds of a thesis-order state.
pub fn split(x: &Vector6) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(x[0], x[2], x[4]),
        Vector3::new(x[1], x[3], x[5]),
    )
}

/// A 6×6 matrix in thesis order from its four 3×3 blocks: `pp` maps angles to angle rows,
/// `pv` speeds to angle rows, `vp` angles to speed rows, `vv` speeds to speed rows.
pub fn assemble_blocks(
    pp: &Matrix3<f64>,
    pv: &Matrix3<f64>,
    vp: &Matrix3<f64>,
    vv: &Matrix3<f64>,
) -> Matrix6 {
    Matrix6::from_fn(|r, c| {
        let (i, j) = (r / 2, c / 2);
        match (r % 2, c % 2) {
            (0, 0) => pp[(i, j)],
            (0, _) => pv[(i, j)],
            (_, 0) => vp[(i, j)],
            _ => vv[(i, j)],
        }
    })
}

/// A = [[0, I], [pos, vel]] in thesis order: θ̇ rows are the identity coupling, θ̈ rows carry
/// the position and velocity blocks.
pub fn assemble(pos: &Matrix3<f64>, vel: &Matrix3<f64>) -> Matrix6 {
    assemble_blocks(&Matrix3::zeros(), &Matrix3::identity(), pos, vel)
}

/// A 6×3 input matrix in thesis order from its angle-row and speed-row blocks.
pub fn assemble_input(pos: &Matrix3<f64>, vel: &Matrix3<f64>) -> InputMatrix {
    InputMatrix::from_fn(|r, c| {
        if r % 2 == 0 {
            pos[(r / 2, c)]
        } else {
            vel[(r / 2, c)]
        }
    })
}

/// Places a 3×3 block on the speed rows and columns: E X Eᵀ with E the speed selector.
pub fn on_speeds(x: &Matrix3<f64>) -> Matrix6 {
    Matrix6::from_fn(|i, j| {
        if i % 2 == 1 && j % 2 == 1 {
            x[(i / 2, j / 2)]
        } else {
            0.0
        }
    })
}

/// The tracking-error SDC of docs/model.md §7: A = [[0, I], [0, −M⁻¹(C + D)]], B = [[0], [M⁻¹]].
/// Returns A and M⁻¹ (B's only nonzero block).
pub fn tracking_error_sdc(
    dynamics: &ArmDynamics,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
) -> Option<(Matrix6, Matrix3<f64>)> {
    let (vel, m_inv) = tracking_error_blocks(dynamics, None, q, qd)?;
    Some((assemble(&Matrix3::zeros(), &vel), m_inv))
}

/// The velocity block V = −M⁻¹(C + D + D_emf) of the tracking-error SDC and M⁻¹. `back_emf`
/// is the diagonal of D_emf when the design keeps the motors' back-EMF damping in the plant
/// (the sampled design in motor mode, docs/model.md §10), None otherwise.
pub fn tracking_error_blocks(
    dynamics: &ArmDynamics,
    back_emf: Option<&Vector3<f64>>,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    let link = dynamics.data(q);
    let m_inv = dynamics.mass_factor_at(&link)?.inverse();
    let mut damping = dynamics.coriolis_matrix_at(&link, qd) + dynamics.damping_matrix();
    if let Some(emf) = back_emf {
        damping += Matrix3::from_diagonal(emf);
    }
    Some((-m_inv * damping, m_inv))
}

/// The plant's SDC with gravity (docs/model.md §8): A = [[0, I], [−M⁻¹G̃, −M⁻¹(C + D + D_emf)]],
/// with G = G̃ q exactly and D_emf the quasi-static back-EMF damping (zero without motors).
pub fn plant_sdc(
    dynamics: &ArmDynamics,
    back_emf: &Vector3<f64>,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
) -> Option<Matrix6> {
    let link = dynamics.data(q);
    let m_inv = dynamics.mass_factor_at(&link)?.inverse();
    let pos = -m_inv * dynamics.gravity_sdc_at(q, &link);
    let vel = -m_inv
        * (dynamics.coriolis_matrix_at(&link, qd)
            + dynamics.damping_matrix()
            + Matrix3::from_diagonal(back_emf));
    Some(assemble(&pos, &vel))
}

/// Relative threshold of the rank tests on normalised Krylov columns.
const RANK_TOLERANCE: f64 = 1e-10;

/// Cholesky with every pivot above RANK_TOLERANCE times the largest diagonal entry: the Gram
/// matrix of the normalised columns has full rank. (Cheaper than its eigenvalues; the pivots
/// bound the smallest eigenvalue from above, which is enough to separate the full-rank SDC
/// structures from the exactly rank-deficient ones these tests exist for.)
fn positive_definite(gram: &Matrix6) -> bool {
    let scale = (0..6).map(|i| gram[(i, i)]).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 {
        return false;
    }
    let mut l = Matrix6::zeros();
    for j in 0..6 {
        let d = gram[(j, j)] - (0..j).map(|k| l[(j, k)] * l[(j, k)]).sum::<f64>();
        if d.is_nan() || d <= RANK_TOLERANCE * scale {
            return false;
        }
        let root = d.sqrt();
        l[(j, j)] = root;
        for i in j + 1..6 {
            l[(i, j)] = (gram[(i, j)] - (0..j).map(|k| l[(i, k)] * l[(j, k)]).sum::<f64>()) / root;
        }
    }
    true
}

/// Whether the columns `b` (with `used` of them nonzero) and their images under powers of A
/// span R⁶: controllability of (A, B), or observability of (A, C) with (Aᵀ, Cᵀ). Each Krylov
/// column is normalised before it enters the Gram matrix, so the test is independent of the
/// very different scales of the arm's blocks; it stops as soon as the rank is full.
pub fn spans_state_space(a: &Matrix6, b: &SMatrix<f64, 6, 6>, used: usize) -> bool {
    let mut block = *b;
    let mut gram = Matrix6::zeros();
    for _ in 0..6 {
        for c in block.column_iter().take(used) {
            let norm = c.norm();
            if norm > 0.0 && norm.is_finite() {
                let u = c / norm;
                gram += u * u.transpose();
            }
        }
        if positive_definite(&gram) {
            return true;
        }
        // Only the `used` columns are nonzero.
        for c in 0..used {
            let next = a * block.column(c);
            block.set_column(c, &next);
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use arm_model::params::ArmParams;

    #[test]
    fn sdc_reproduces_the_dynamics() {
        let d = ArmDynamics::bare(&ArmParams::default());
        let (q, qd) = (Vector3::new(0.3, -0.7, 1.1), Vector3::new(0.5, -1.0, 2.0));
        let x = thesis_state(&q, &qd);
        let a = plant_sdc(&d, &Vector3::zeros(), &q, &qd).unwrap();
        let acc = d.acceleration(&q, &qd, &Vector3::zeros()).unwrap();
        let xdot = a * x;
        let (qdot, qddot) = split(&xdot);
        assert!((qdot - qd).norm() < 1e-14);
        assert!(
            (qddot - acc).norm() < 1e-9 * acc.norm().max(1.0),
            "{qddot} vs {acc}"
        );
    }

    #[test]
    fn rank_tests() {
        let d = ArmDynamics::bare(&ArmParams::default());
        let (q, qd) = (Vector3::new(0.3, -0.7, 1.1), Vector3::new(0.5, -1.0, 2.0));
        let (a, m_inv) = tracking_error_sdc(&d, &q, &qd).unwrap();
        let mut b = SMatrix::<f64, 6, 6>::zeros();
        for i in 0..3 {
            for j in 0..3 {
                b[(2 * i + 1, j)] = m_inv[(i, j)];
            }
        }
        assert!(spans_state_space(&a, &b, 3));
        // One input only on joint 1 of a decoupled triple integrator chain is not enough.
        let mut only_first = SMatrix::<f64, 6, 6>::zeros();
        only_first[(1, 0)] = 1.0;
        assert!(!spans_state_space(
            &assemble(&Matrix3::zeros(), &Matrix3::zeros()),
            &only_first,
            1
        ));
        // Positions measured only: observable through A's identity coupling.
        let ao = plant_sdc(&d, &Vector3::zeros(), &q, &qd).unwrap();
        let mut ct = SMatrix::<f64, 6, 6>::zeros();
        for (col, state) in [0, 2, 4].iter().enumerate() {
            ct[(*state, col)] = 1.0;
        }
        assert!(spans_state_space(&ao.transpose(), &ct, 3));
    }
}
