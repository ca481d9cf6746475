//! Lagrangian dynamics of the arm (docs/model.md §2), derived from the energies, not transcribed
//! from the thesis's expanded formulas.
//!
//! In absolute link angles φ = S θ the kinetic energy is T = ½ φ̇ᵀ H(φ) φ̇ with
//! H_ij = h_ij cos(φ_i − φ_j) and constant couplings
//! h_ii = I_i + m_i a_i² + l_i² Σ_{k>i} m_k,  h_ij = l_i (m_j a_j + l_j Σ_{k>j} m_k) (i < j),
//! and the potential energy is V = −Σ_j γ_j cos φ_j with γ_j = g (m_j a_j + l_j Σ_{k>j} m_k).
//! Lagrange's equations give in joint coordinates
//! M = Sᵀ H S,  C = Sᵀ C_φ S with (C_φ)_ij = h_ij sin(φ_i − φ_j) φ̇_j,  G = Sᵀ (γ_j sin φ_j),
//! and D_μ = Sᵀ diag(μ) S from the Rayleigh function ½ Σ μ_k φ̇_k² (thesis 2.58–2.61).
//! With this C, Ṁ − 2C is skew-symmetric. The motors' reflected rotor inertia and friction
//! (docs/model.md §3) are added on the diagonals of M and D.

use crate::chain::{ChainData, ChainModel};
use crate::params::{ArmParams, MotorParams, ParamError, PlantParams, Structure};
use crate::spd::Ldl3;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// S: absolute link angles from relative joint angles, φ = S θ.
fn s_matrix() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0)
}

/// The thesis's dissipation D_μ = Sᵀ diag(μ) S, from the Rayleigh function ½ Σ μ_k φ̇_k² on the
/// absolute link speeds (docs/model.md §2).
pub fn rayleigh_damping(mu: &[f64; 3]) -> Matrix3<f64> {
    let s = s_matrix();
    s.transpose() * Matrix3::from_diagonal(&Vector3::from(*mu)) * s
}

/// Absolute link angles φ = S θ (docs/model.md §1).
pub fn absolute_angles(theta: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        theta[0],
        theta[0] + theta[1],
        theta[0] + theta[1] + theta[2],
    )
}

/// The arm's dynamics: its structure's constants, precomputed, with the damping and the rotors'
/// share common to every structure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmDynamics {
    form: Form,
    /// D_μ (or a chain's damping) + reflected rotor friction.
    damping: Matrix3<f64>,
    /// Reflected rotor inertia N² J_m per joint (zero for the bare arm).
    rotor_inertia: Vector3<f64>,
}

/// What the arm is: the thesis's planar arm in closed form (§2), or any serial chain (§2.1).
#[allow(clippy::large_enum_variant)] // held by value: the dynamics must stay one `Copy` value
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
enum Form {
    Planar {
        /// Kinetic couplings h_ij (symmetric).
        h: Matrix3<f64>,
        /// Gravity coefficients γ_j [N m].
        gamma: Vector3<f64>,
    },
    Chain(ChainModel),
}

/// The work of one configuration (Pinocchio's Data beside its Model): the planar arm's
/// trigonometry, or a chain's kinematics and Jacobians. Made by [`ArmDynamics::data`], and
/// meaningful only to the dynamics that made it.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmData {
    Planar(LinkAngles),
    Chain(ChainData),
}

impl ArmDynamics {
    /// The dynamics `params` describe, by their `structure`, with the rotors of `motors` when
    /// the motors are modelled (the parameters validated first).
    pub fn new(
        params: &PlantParams,
        motors: Option<&[MotorParams; 3]>,
    ) -> Result<Self, ParamError> {
        params.validate()?;
        Ok(match params.structure {
            Structure::Planar => match motors {
                Some(m) => ArmDynamics::with_motors(&params.arm, m),
                None => ArmDynamics::bare(&params.arm),
            },
            Structure::Chain => {
                let dynamics = ArmDynamics::chain(
                    ChainModel::new(&params.chain.chain())?,
                    params.chain.damping_matrix(),
                    motors,
                );
                dynamics.check_mass_matrix()?;
                dynamics
            }
        })
    }

    /// Refuses a chain whose M is singular at θ = 0 (a joint that moves no inertia: every mass
    /// beyond it on its axis, none with inertia about it), naming that joint's link; the planar
    /// arm's validated parameters exclude it.
    fn check_mass_matrix(&self) -> Result<(), ParamError> {
        let m = self.mass_matrix(&Vector3::zeros());
        // The leading minors: the first joint k whose block is singular is the one that moves
        // nothing the joints before it do not.
        for k in 0..3 {
            let minor = m.view((0, 0), (k + 1, k + 1)).determinant();
            let scale = (0..=k)
                .map(|i| m[(i, i)])
                .product::<f64>()
                .abs()
                .max(f64::MIN_POSITIVE);
            if minor.is_nan() || minor <= 1e-12 * scale {
                return Err(ParamError {
                    name: format!("link{}_inertia", k + 1),
                    value: m[(k, k)],
                    rule: "(the mass matrix's diagonal entry, the value) leaves the mass matrix \
                           singular: the joint moves no inertia (the links beyond it have their \
                           masses on its axis and no inertia about it); give them their inertia",
                });
            }
        }
        Ok(())
    }

    /// A chain's model (None for the planar arm).
    pub fn chain_model(&self) -> Option<&ChainModel> {
        match &self.form {
            Form::Chain(chain) => Some(chain),
            Form::Planar { .. } => None,
        }
    }

    /// The bare arm, driven by ideal joint torques.
    pub fn bare(arm: &ArmParams) -> Self {
        Self::with_rotors(arm, Vector3::zeros(), Vector3::zeros())
    }

    /// The arm with a gearmotor on every joint: reflected rotor inertia and friction added.
    pub fn with_motors(arm: &ArmParams, motors: &[MotorParams; 3]) -> Self {
        Self::with_rotors(
            arm,
            Vector3::from_fn(|k, _| motors[k].reflected_inertia()),
            Vector3::from_fn(|k, _| motors[k].reflected_friction()),
        )
    }

    fn with_rotors(
        arm: &ArmParams,
        rotor_inertia: Vector3<f64>,
        rotor_friction: Vector3<f64>,
    ) -> Self {
        let a = Vector3::from_fn(|k, _| arm.cm[k] * arm.l[k]);
        // Mass carried beyond joint j+1 (links after link j).
        let outboard = |j: usize| arm.m[j + 1..].iter().sum::<f64>();
        // First moment of link j and everything beyond it about joint j.
        let moment = |j: usize| arm.m[j] * a[j] + arm.l[j] * outboard(j);
        let h = Matrix3::from_fn(|i, j| match i.cmp(&j) {
            std::cmp::Ordering::Equal => {
                arm.inertia[i] + arm.m[i] * a[i] * a[i] + arm.l[i] * arm.l[i] * outboard(i)
            }
            std::cmp::Ordering::Less => arm.l[i] * moment(j),
            std::cmp::Ordering::Greater => arm.l[j] * moment(i),
        });
        let gamma = Vector3::from_fn(|j, _| arm.g * moment(j));
        ArmDynamics {
            form: Form::Planar { h, gamma },
            damping: rayleigh_damping(&arm.mu) + Matrix3::from_diagonal(&rotor_friction),
            rotor_inertia,
        }
    }

    /// A serial chain (§2.1) with the constant symmetric joint damping `damping` (URDF's joint
    /// damping on its diagonal; the thesis's dissipation is [`rayleigh_damping`]) and, with
    /// motors, their reflected rotor inertia and friction.
    pub fn chain(
        chain: ChainModel,
        damping: Matrix3<f64>,
        motors: Option<&[MotorParams; 3]>,
    ) -> Self {
        let rotor = |f: fn(&MotorParams) -> f64| {
            motors.map_or_else(Vector3::zeros, |m| Vector3::from_fn(|k, _| f(&m[k])))
        };
        ArmDynamics {
            form: Form::Chain(chain),
            damping: damping + Matrix3::from_diagonal(&rotor(MotorParams::reflected_friction)),
            rotor_inertia: rotor(MotorParams::reflected_inertia),
        }
    }

    /// The work of the configuration θ, for the `_at` functions.
    pub fn data(&self, theta: &Vector3<f64>) -> ArmData {
        match &self.form {
            Form::Planar { .. } => ArmData::Planar(LinkAngles::new(theta)),
            Form::Chain(chain) => ArmData::Chain(chain.data(theta)),
        }
    }

    /// M(θ), symmetric positive definite, rotor inertia included.
    pub fn mass_matrix(&self, theta: &Vector3<f64>) -> Matrix3<f64> {
        self.mass_matrix_at(&self.data(theta))
    }

    /// M at a configuration's data.
    pub fn mass_matrix_at(&self, data: &ArmData) -> Matrix3<f64> {
        let links = match (&self.form, data) {
            (Form::Planar { h, .. }, ArmData::Planar(link)) => planar_mass_matrix(h, link),
            (Form::Chain(chain), ArmData::Chain(data)) => chain.mass_matrix(data),
            _ => unreachable!("{MISMATCH}"),
        };
        links + Matrix3::from_diagonal(&self.rotor_inertia)
    }

    /// The factorisation of M at a configuration's data, for M⁻¹ and its solves (None if M is
    /// not positive definite, which a validated model's never is).
    pub fn mass_factor_at(&self, data: &ArmData) -> Option<Ldl3> {
        Ldl3::new(&self.mass_matrix_at(data))
    }

    /// C(θ, θ̇), the Christoffel-consistent choice for which Ṁ − 2C is skew-symmetric.
    pub fn coriolis_matrix(&self, theta: &Vector3<f64>, omega: &Vector3<f64>) -> Matrix3<f64> {
        self.coriolis_matrix_at(&self.data(theta), omega)
    }

    /// C at a configuration's data.
    pub fn coriolis_matrix_at(&self, data: &ArmData, omega: &Vector3<f64>) -> Matrix3<f64> {
        match (&self.form, data) {
            (Form::Planar { h, .. }, ArmData::Planar(link)) => {
                let phi_dot = absolute_angles(omega);
                let c_phi = Matrix3::from_fn(|i, j| h[(i, j)] * link.sin_diff[(i, j)] * phi_dot[j]);
                let s = s_matrix();
                s.transpose() * c_phi * s
            }
            (Form::Chain(chain), ArmData::Chain(data)) => chain.coriolis_matrix(data, omega),
            _ => unreachable!("{MISMATCH}"),
        }
    }

    /// G(θ) = ∂V/∂θ.
    pub fn gravity(&self, theta: &Vector3<f64>) -> Vector3<f64> {
        self.gravity_at(&self.data(theta))
    }

    /// G at a configuration's data.
    pub fn gravity_at(&self, data: &ArmData) -> Vector3<f64> {
        match (&self.form, data) {
            (Form::Planar { gamma, .. }, ArmData::Planar(link)) => {
                s_matrix().transpose() * gamma.component_mul(&link.sin)
            }
            (Form::Chain(chain), ArmData::Chain(data)) => chain.gravity(data),
            _ => unreachable!("{MISMATCH}"),
        }
    }

    /// G̃(θ) with G(θ) = G(0) + G̃(θ) θ exactly (docs/model.md §8, §2.1): the mean value
    /// ∫₀¹ ∂G/∂θ(sθ) ds. For the planar arm G(0) = 0 and G̃ = Sᵀ diag(γ_j sin φ_j / φ_j) S,
    /// finite everywhere (sin x / x → 1 at 0); for a chain it is a quadrature.
    pub fn gravity_sdc(&self, theta: &Vector3<f64>) -> Matrix3<f64> {
        self.gravity_sdc_at(theta, &self.data(theta))
    }

    /// G̃ at θ and its configuration's data.
    pub fn gravity_sdc_at(&self, theta: &Vector3<f64>, data: &ArmData) -> Matrix3<f64> {
        match (&self.form, data) {
            (Form::Planar { gamma, .. }, ArmData::Planar(link)) => {
                let sinc = |j: usize| {
                    let x = link.phi[j];
                    if x.abs() < 1e-4 {
                        1.0 - x * x / 6.0
                    } else {
                        link.sin[j] / x
                    }
                };
                let diag = Vector3::from_fn(|j, _| gamma[j] * sinc(j));
                let s = s_matrix();
                s.transpose() * Matrix3::from_diagonal(&diag) * s
            }
            (Form::Chain(chain), ArmData::Chain(_)) => chain.gravity_secant(theta),
            _ => unreachable!("{MISMATCH}"),
        }
    }

    /// D: joint dissipation plus reflected rotor friction (constant).
    pub fn damping_matrix(&self) -> Matrix3<f64> {
        self.damping
    }

    /// ∂(C θ̇ + D θ̇)/∂θ̇ = 2C + D, the speed Jacobian of the velocity-dependent torques (C θ̇ is
    /// quadratic in θ̇ with Christoffel symbols symmetric in their speeds); for the planar arm
    /// Sᵀ (h ∘ sin(φ_i − φ_j)) diag(2 φ̇) S + D (the plant's integrator linearises with it,
    /// docs/model.md §15).
    pub fn speed_jacobian_at(&self, data: &ArmData, omega: &Vector3<f64>) -> Matrix3<f64> {
        match (&self.form, data) {
            (Form::Planar { h, .. }, ArmData::Planar(link)) => {
                let phi_dot = absolute_angles(omega);
                let s = s_matrix();
                s.transpose()
                    * h.component_mul(&link.sin_diff)
                    * Matrix3::from_diagonal(&(2.0 * phi_dot))
                    * s
                    + self.damping
            }
            _ => 2.0 * self.coriolis_matrix_at(data, omega) + self.damping,
        }
    }

    /// Kinetic energy ½ θ̇ᵀ M θ̇ (the rotors' share included when they are modelled).
    pub fn kinetic_energy(&self, theta: &Vector3<f64>, omega: &Vector3<f64>) -> f64 {
        0.5 * omega.dot(&(self.mass_matrix(theta) * omega))
    }

    /// Potential energy V: for the planar arm Σ m_k g (c_k)_y, zero at the height of the base;
    /// for a chain −Σ m_k gᵀ c_k.
    pub fn potential_energy(&self, theta: &Vector3<f64>) -> f64 {
        match &self.form {
            Form::Planar { gamma, .. } => -gamma.dot(&LinkAngles::new(theta).cos),
            Form::Chain(chain) => chain.potential_energy(&chain.data(theta)),
        }
    }

    /// θ̈ from M θ̈ = τ − C θ̇ − G − D θ̇. M is positive definite for physical parameters, so
    /// the factorisation cannot fail for a validated model; `None` means it did.
    pub fn acceleration(
        &self,
        theta: &Vector3<f64>,
        omega: &Vector3<f64>,
        tau: &Vector3<f64>,
    ) -> Option<Vector3<f64>> {
        match &self.form {
            Form::Planar { h, gamma } => {
                let link = LinkAngles::new(theta);
                // C θ̇ = Sᵀ (C_φ φ̇), (C_φ φ̇)_i = Σ_j h_ij sin(φ_i − φ_j) φ̇_j²: a vector, no
                // matrix.
                let phi_dot = absolute_angles(omega);
                let phi_dot_sq = phi_dot.component_mul(&phi_dot);
                let coriolis = h.component_mul(&link.sin_diff) * phi_dot_sq;
                let rhs = tau
                    - s_matrix().transpose() * (coriolis + gamma.component_mul(&link.sin))
                    - self.damping * omega;
                let m = planar_mass_matrix(h, &link) + Matrix3::from_diagonal(&self.rotor_inertia);
                Ldl3::new(&m).map(|m| m.solve(&rhs))
            }
            Form::Chain(chain) => {
                let data = ArmData::Chain(chain.data(theta));
                let rhs = tau
                    - (self.coriolis_matrix_at(&data, omega) + self.damping) * omega
                    - self.gravity_at(&data);
                self.mass_factor_at(&data).map(|m| m.solve(&rhs))
            }
        }
    }
}

/// The planar arm's M without rotors, Sᵀ H S: (Sᵀ H S)_ij = Σ_{a ≥ i, b ≥ j} H_ab, suffix sums
/// over H's columns, then its rows (twelve additions in place of two generic matrix products,
/// at every right-hand side).
fn planar_mass_matrix(h: &Matrix3<f64>, link: &LinkAngles) -> Matrix3<f64> {
    let mut m = h.component_mul(&link.cos_diff);
    for k in 0..3 {
        m[(k, 1)] += m[(k, 2)];
        m[(k, 0)] += m[(k, 1)];
    }
    for k in 0..3 {
        m[(1, k)] += m[(2, k)];
        m[(0, k)] += m[(1, k)];
    }
    m
}

/// What the `_at` functions say when handed another structure's data (a programming error).
const MISMATCH: &str = "configuration data made by an arm of another structure";

/// The trigonometry of one configuration: the absolute link angles φ = S θ, their sines and
/// cosines, and those of their differences φ_i − φ_j, which are everything M, C, G and G̃
/// need. Three `sin_cos` calls; the differences follow by the angle-subtraction identities
/// (to within a rounding of the direct values), with exact 1 and 0 on the diagonal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkAngles {
    pub phi: Vector3<f64>,
    pub sin: Vector3<f64>,
    pub cos: Vector3<f64>,
    /// cos(φ_i − φ_j) and sin(φ_i − φ_j).
    pub cos_diff: Matrix3<f64>,
    pub sin_diff: Matrix3<f64>,
}

impl LinkAngles {
    pub fn new(theta: &Vector3<f64>) -> Self {
        let phi = absolute_angles(theta);
        let sc = phi.map(f64::sin_cos);
        let sin = sc.map(|(s, _)| s);
        let cos = sc.map(|(_, c)| c);
        let cos_diff = Matrix3::from_fn(|i, j| {
            if i == j {
                1.0
            } else {
                cos[i] * cos[j] + sin[i] * sin[j]
            }
        });
        let sin_diff = Matrix3::from_fn(|i, j| {
            if i == j {
                0.0
            } else {
                sin[i] * cos[j] - cos[i] * sin[j]
            }
        });
        LinkAngles {
            phi,
            sin,
            cos,
            cos_diff,
            sin_diff,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::PlantParams;
    use std::f64::consts::PI;

    fn arm() -> ArmDynamics {
        ArmDynamics::bare(&ArmParams::default())
    }

    fn states() -> Vec<(Vector3<f64>, Vector3<f64>)> {
        // A fixed, spread-out set of states (deterministic, no RNG needed).
        (0..50)
            .map(|n| {
                let x = n as f64;
                (
                    Vector3::new(
                        (1.3 * x).sin() * 3.0,
                        (0.7 * x).cos() * 2.5,
                        (2.1 * x).sin() * 3.1,
                    ),
                    Vector3::new(
                        (0.4 * x).cos() * 5.0,
                        (1.9 * x).sin() * 4.0,
                        (x).cos() * 6.0,
                    ),
                )
            })
            .collect()
    }

    #[test]
    fn static_gravity_torque_matches_model_md() {
        let g = arm().gravity(&Vector3::new(PI / 2.0, 0.0, 0.0));
        let expected = [1.9060, 0.8471, 0.2118];
        for k in 0..3 {
            assert!((g[k] - expected[k]).abs() < 5e-5, "G[{k}] = {}", g[k]);
        }
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential() {
        let a = arm();
        for (q, _) in states() {
            let eps = 1e-6;
            for k in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[k] += eps;
                qm[k] -= eps;
                let fd = (a.potential_energy(&qp) - a.potential_energy(&qm)) / (2.0 * eps);
                assert!((fd - a.gravity(&q)[k]).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let p = PlantParams::default();
        for dynamics in [arm(), ArmDynamics::with_motors(&p.arm, &p.motors)] {
            for (q, _) in states() {
                let m = dynamics.mass_matrix(&q);
                assert!((m - m.transpose()).norm() < 1e-15);
                let eig = m.symmetric_eigenvalues();
                assert!(eig.min() > 0.0, "eigenvalues {eig}");
            }
        }
    }

    #[test]
    fn coriolis_is_the_christoffel_form() {
        let a = arm();
        crate::testing::assert_christoffel(
            |q| a.mass_matrix(q),
            |q, qd| a.coriolis_matrix(q, qd),
            &states(),
        );
    }

    #[test]
    fn gravity_sdc_factorises_gravity_exactly() {
        let a = arm();
        for (q, _) in states() {
            let diff = a.gravity_sdc(&q) * q - a.gravity(&q);
            assert!(diff.norm() < 1e-13, "{diff}");
        }
        let tiny = Vector3::new(1e-9, -2e-9, 0.0);
        assert!((a.gravity_sdc(&tiny) * tiny - a.gravity(&tiny)).norm() < 1e-20);
    }

    #[test]
    fn link_angles_match_the_direct_trigonometry() {
        for (q, _) in states() {
            let link = LinkAngles::new(&q);
            let phi = absolute_angles(&q);
            for i in 0..3 {
                assert!((link.sin[i] - phi[i].sin()).abs() < 1e-16);
                assert!((link.cos[i] - phi[i].cos()).abs() < 1e-16);
                for j in 0..3 {
                    assert!((link.cos_diff[(i, j)] - (phi[i] - phi[j]).cos()).abs() < 1e-15);
                    assert!((link.sin_diff[(i, j)] - (phi[i] - phi[j]).sin()).abs() < 1e-15);
                }
            }
        }
    }

    #[test]
    fn acceleration_solves_the_equations_of_motion() {
        // M θ̈ + C θ̇ + G + D θ̇ = τ with the matrix forms, independent of the vector shortcut.
        let p = PlantParams::default();
        for dynamics in [arm(), ArmDynamics::with_motors(&p.arm, &p.motors)] {
            for (q, qd) in states() {
                let tau = Vector3::new(qd[2], -q[0], 0.5);
                let acc = dynamics.acceleration(&q, &qd, &tau).unwrap();
                let lhs = dynamics.mass_matrix(&q) * acc
                    + (dynamics.coriolis_matrix(&q, &qd) + dynamics.damping_matrix()) * qd
                    + dynamics.gravity(&q);
                assert!((lhs - tau).norm() < 1e-12 * (1.0 + tau.norm() + lhs.norm()));
            }
        }
    }

    #[test]
    fn speed_jacobian_matches_finite_differences() {
        let arm =
            ArmDynamics::with_motors(&PlantParams::default().arm, &PlantParams::default().motors);
        for (q, w) in states() {
            let torque =
                |w: &Vector3<f64>| arm.coriolis_matrix(&q, w) * w + arm.damping_matrix() * w;
            let j = arm.speed_jacobian_at(&arm.data(&q), &w);
            for k in 0..3 {
                let d = Vector3::from_fn(|i, _| if i == k { 1e-6 } else { 0.0 });
                // C θ̇ is quadratic in θ̇: the central difference is exact up to rounding.
                let fd = (torque(&(w + d)) - torque(&(w - d))) / 2e-6;
                assert!(
                    (fd - j.column(k)).norm() < 1e-8 * (1.0 + j.norm()),
                    "{fd} {j}"
                );
            }
        }
    }

    #[test]
    fn the_planar_arm_as_a_chain_has_the_same_dynamics() {
        use crate::chain::{Chain, ChainModel};
        let p = PlantParams::default();
        let chain = ChainModel::new(&Chain::planar(&p.arm)).unwrap();
        let pairs = [
            (
                arm(),
                ArmDynamics::chain(chain, rayleigh_damping(&p.arm.mu), None),
            ),
            (
                ArmDynamics::with_motors(&p.arm, &p.motors),
                ArmDynamics::chain(chain, rayleigh_damping(&p.arm.mu), Some(&p.motors)),
            ),
        ];
        let close = |a: Matrix3<f64>, b: Matrix3<f64>| (a - b).norm() <= 1e-12 * b.norm().max(1.0);
        for (planar, general) in pairs {
            assert_eq!(planar.damping_matrix(), general.damping_matrix());
            for (q, qd) in states() {
                let (pd, gd) = (planar.data(&q), general.data(&q));
                assert!(close(
                    planar.mass_matrix_at(&pd),
                    general.mass_matrix_at(&gd)
                ));
                assert!(close(
                    planar.speed_jacobian_at(&pd, &qd),
                    general.speed_jacobian_at(&gd, &qd)
                ));
                assert!(close(planar.gravity_sdc(&q), general.gravity_sdc(&q)));
                let tau = Vector3::new(qd[2], -q[0], 0.5);
                let (a, b) = (
                    planar.acceleration(&q, &qd, &tau).unwrap(),
                    general.acceleration(&q, &qd, &tau).unwrap(),
                );
                assert!((a - b).norm() <= 1e-12 * a.norm().max(1.0), "{a} {b}");
                let energy = |d: &ArmDynamics| d.kinetic_energy(&q, &qd) + d.potential_energy(&q);
                assert!((energy(&planar) - energy(&general)).abs() <= 1e-13);
            }
        }
    }

    #[test]
    fn hanging_arm_is_an_equilibrium() {
        let acc = arm()
            .acceleration(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros())
            .unwrap();
        assert!(acc.norm() < 1e-15);
    }
}
