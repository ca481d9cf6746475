//! The rigid-body terms of any serial chain of three revolute joints (docs/model.md §2.1): the
//! arm a URDF describes, its joints placed and pointed anywhere, its links' inertials full
//! tensors, gravity any vector.
//!
//! As in Pinocchio, the model (what the URDF says, [`ChainModel`]) is apart from the work of one
//! configuration ([`ChainData`]): the joints' axes and origins, the links' centres of mass and
//! inertias in the base frame, and the centres' Jacobians. From the data
//! M = Σ_i m_i J_viᵀ J_vi + J_ωiᵀ I_i J_ωi, G = −Σ_i m_i J_viᵀ g,
//! and C in the Christoffel form C_ij = Σ_k Γ_ijk q̇_k, Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk),
//! from the exact derivatives of the Jacobians (the chain rule of rigid rotations, below), so
//! that Ṁ − 2C is skew-symmetric and ∂(C q̇)/∂q̇ = 2C. For three joints this explicit form costs
//! a few microseconds; the thesis's planar arm keeps its closed form (`arm.rs`), which a test
//! holds to this one.
//!
//! Hand-written: no maintained Rust crate computes the Christoffel C of a URDF chain in fixed-size
//! nalgebra types without allocating (the FMU's state must stay one `Copy` value).

use crate::params::{check, ChainParams, ParamError, Rule};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Unit, Vector3};
use serde::{Deserialize, Serialize};

/// A revolute joint as URDF states it: its frame's origin in the parent link's frame (`xyz`,
/// `rpy`: roll, pitch, yaw about fixed x, y, z) and its axis in its own frame (any nonzero
/// vector; it is normalised). The child link's frame is the joint's frame turned by q about the
/// axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    pub axis: [f64; 3],
}

/// A link's inertial as URDF states it: the mass, the inertial frame's origin (the centre of
/// mass) and rpy in the link's frame, and the inertia tensor about the centre of mass in the
/// inertial frame, [ixx, ixy, ixz, iyy, iyz, izz].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inertial {
    pub mass: f64,
    pub xyz: [f64; 3],
    pub rpy: [f64; 3],
    pub inertia: [f64; 6],
}

/// A serial chain of three revolute joints, link k moved by joint k, under the gravity vector
/// `gravity` [m/s²] in the base frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chain {
    pub joints: [Joint; 3],
    pub links: [Inertial; 3],
    pub gravity: [f64; 3],
}

#[cfg(test)]
impl Chain {
    /// The thesis's planar arm (docs/model.md §1) as a chain: every axis along z, joint k + 1 at
    /// l_k down link k's frame (−y at θ = 0), link k's centre of mass at cm_k l_k down it, its
    /// inertia a thin rod's along y (I_k about x and z, none about y), gravity g along −y.
    /// The Rayleigh dissipation μ is not the chain's: it is the damping matrix Sᵀ diag(μ) S.
    pub fn planar(arm: &crate::params::ArmParams) -> Self {
        let down = |length: f64| [0.0, -length, 0.0];
        Chain {
            joints: std::array::from_fn(|k| Joint {
                xyz: if k == 0 { [0.0; 3] } else { down(arm.l[k - 1]) },
                rpy: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
            }),
            links: std::array::from_fn(|k| Inertial {
                mass: arm.m[k],
                xyz: down(arm.cm[k] * arm.l[k]),
                rpy: [0.0; 3],
                inertia: [arm.inertia[k], 0.0, 0.0, 0.0, 0.0, arm.inertia[k]],
            }),
            gravity: [0.0, -arm.g, 0.0],
        }
    }
}

impl ChainParams {
    /// The chain these parameters describe.
    pub fn chain(&self) -> Chain {
        let joint = |xyz: [f64; 3], rpy: [f64; 3], axis: [f64; 3]| Joint { xyz, rpy, axis };
        let link = |mass: f64, xyz: [f64; 3], rpy: [f64; 3], inertia: [f64; 6]| Inertial {
            mass,
            xyz,
            rpy,
            inertia,
        };
        Chain {
            joints: [
                joint(self.joint1_xyz, self.joint1_rpy, self.joint1_axis),
                joint(self.joint2_xyz, self.joint2_rpy, self.joint2_axis),
                joint(self.joint3_xyz, self.joint3_rpy, self.joint3_axis),
            ],
            links: [
                link(
                    self.link1_mass,
                    self.link1_com,
                    self.link1_rpy,
                    self.link1_inertia,
                ),
                link(
                    self.link2_mass,
                    self.link2_com,
                    self.link2_rpy,
                    self.link2_inertia,
                ),
                link(
                    self.link3_mass,
                    self.link3_com,
                    self.link3_rpy,
                    self.link3_inertia,
                ),
            ],
            gravity: self.gravity,
        }
    }

    /// Link `k` (0-based) with its mass scaled by `mass`, its length (the next joint's placement,
    /// the tip's for the last link) by `length`, its centre of mass by `com` × `length` and its
    /// inertia tensor by `mass` × `length`² (docs/model.md §5, the planar arm's rule).
    pub fn scale_link(&mut self, k: usize, mass: f64, length: f64, com: f64) {
        let (link_mass, link_com, inertia, next) = match k {
            0 => (
                &mut self.link1_mass,
                &mut self.link1_com,
                &mut self.link1_inertia,
                &mut self.joint2_xyz,
            ),
            1 => (
                &mut self.link2_mass,
                &mut self.link2_com,
                &mut self.link2_inertia,
                &mut self.joint3_xyz,
            ),
            _ => (
                &mut self.link3_mass,
                &mut self.link3_com,
                &mut self.link3_inertia,
                &mut self.tip_xyz,
            ),
        };
        *link_mass *= mass;
        link_com.iter_mut().for_each(|c| *c *= com * length);
        inertia
            .iter_mut()
            .for_each(|i| *i *= mass * length * length);
        next.iter_mut().for_each(|x| *x *= length);
    }

    /// Link `k`'s (0-based) figures in the planar arm's terms, for the plant's `*_actual`
    /// outputs: its mass, its length (to the next joint, the tip for the last link), its centre
    /// of mass as a fraction of that length, its centroidal moment of inertia about its joint
    /// axis's direction (as the planar arm's I is centroidal); for
    /// the thesis's arm as a chain, m, l, cm and I.
    pub fn planar_figures(&self, k: usize) -> [f64; 4] {
        let chain = self.chain();
        let (link, joint) = (chain.links[k], chain.joints[k]);
        let length = Vector3::from(match k {
            0 => self.joint2_xyz,
            1 => self.joint3_xyz,
            _ => self.tip_xyz,
        })
        .norm();
        let axis = Vector3::from(joint.axis).normalize();
        let r = rpy(&link.rpy);
        let moment = axis.dot(&(r * tensor(&link.inertia) * r.transpose() * axis));
        // A link of no length (a tool on its joint's axis) has no fraction: 0.
        let fraction = if length > 0.0 {
            Vector3::from(link.xyz).norm() / length
        } else {
            0.0
        };
        [link.mass, length, fraction, moment]
    }

    /// The symmetric damping matrix of (d11, d12, d13, d22, d23, d33).
    pub fn damping_matrix(&self) -> Matrix3<f64> {
        tensor(&self.damping)
    }

    /// Refuses a chain that is not physical (see [`ChainModel::new`]), a damping matrix that
    /// is not positive semi-definite (it would feed energy in) and a tip point not finite.
    pub fn validate(&self) -> Result<(), ParamError> {
        ChainModel::new(&self.chain())?;
        for (k, d) in self.damping.iter().enumerate() {
            check(&format!("damping[{}]", k + 1), *d, Rule::Finite)?;
        }
        let damping = self.damping_matrix();
        let least = damping.symmetric_eigenvalues().min();
        if least < -1e-12 * damping.norm() {
            return Err(ParamError {
                name: "damping".into(),
                value: least,
                rule: "is not physical: the matrix must be positive semi-definite, or it feeds \
                       energy in (its smallest eigenvalue is the value)",
            });
        }
        for (k, x) in self.tip_xyz.iter().enumerate() {
            check(&format!("tip_xyz[{}]", k + 1), *x, Rule::Finite)?;
        }
        Ok(())
    }
}

/// The chain's constants in the form the algorithms use: each joint's placement (rotation and
/// translation in its parent's frame) and unit axis, each link's mass, centre of mass and
/// inertia about it in the link's frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainModel {
    placement_rotation: [Matrix3<f64>; 3],
    placement_translation: [Vector3<f64>; 3],
    axis: [Unit<Vector3<f64>>; 3],
    mass: [f64; 3],
    com: [Vector3<f64>; 3],
    inertia: [Matrix3<f64>; 3],
    gravity: Vector3<f64>,
}

/// R = Rz(yaw) Ry(pitch) Rx(roll), URDF's rpy.
fn rpy(angles: &[f64; 3]) -> Matrix3<f64> {
    Rotation3::from_euler_angles(angles[0], angles[1], angles[2]).into_inner()
}

/// The symmetric tensor of [ixx, ixy, ixz, iyy, iyz, izz].
fn tensor(i: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5])
}

/// [ω]×, the cross-product matrix.
fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    w.cross_matrix()
}

/// Refuses an inertia tensor that no body has: a negative principal moment, or one larger than
/// the sum of the other two (the triangle inequalities). A thin rod's zero moment along it is a
/// body's, as URDF allows.
fn check_inertia(name: &str, inertia: &Matrix3<f64>) -> Result<(), ParamError> {
    let principal = inertia.symmetric_eigenvalues();
    let sum = principal.sum();
    let fails = |value: f64, rule: &'static str| ParamError {
        name: name.to_string(),
        value,
        rule,
    };
    // A moment is zero, or equals the sum of the other two, for a body on a line or in a plane;
    // the eigenvalues' rounding is allowed.
    let slack = 1e-12 * sum.abs();
    if principal.min() < -slack {
        return Err(fails(
            principal.min(),
            "is not physical: it must be positive semi-definite (its smallest principal moment is the value)",
        ));
    }
    let widest = principal.max();
    if widest > sum - widest + slack {
        return Err(fails(
            widest,
            "is not physical: it must satisfy the triangle inequalities (its largest principal \
             moment, the value, exceeds the sum of the other two)",
        ));
    }
    Ok(())
}

impl ChainModel {
    /// The model of `chain`, refusing a non-physical or degenerate description by the name of
    /// its FMI parameter (docs/interface.md): a mass ≤ 0, an inertia tensor no body has, a zero
    /// axis, anything not finite.
    pub fn new(chain: &Chain) -> Result<Self, ParamError> {
        for (k, joint) in chain.joints.iter().enumerate() {
            let j = k + 1;
            for c in 0..3 {
                check(
                    &format!("joint{j}_xyz[{}]", c + 1),
                    joint.xyz[c],
                    Rule::Finite,
                )?;
                check(
                    &format!("joint{j}_rpy[{}]", c + 1),
                    joint.rpy[c],
                    Rule::Finite,
                )?;
                check(
                    &format!("joint{j}_axis[{}]", c + 1),
                    joint.axis[c],
                    Rule::Finite,
                )?;
            }
            let norm = Vector3::from(joint.axis).norm();
            if norm <= 0.0 {
                return Err(ParamError {
                    name: format!("joint{j}_axis"),
                    value: norm,
                    rule: "is not physical: it must be a nonzero vector (the value is its length)",
                });
            }
        }
        for (k, link) in chain.links.iter().enumerate() {
            let j = k + 1;
            check(&format!("link{j}_mass"), link.mass, Rule::Positive)?;
            for c in 0..3 {
                check(
                    &format!("link{j}_com[{}]", c + 1),
                    link.xyz[c],
                    Rule::Finite,
                )?;
                check(
                    &format!("link{j}_rpy[{}]", c + 1),
                    link.rpy[c],
                    Rule::Finite,
                )?;
            }
            for c in 0..6 {
                check(
                    &format!("link{j}_inertia[{}]", c + 1),
                    link.inertia[c],
                    Rule::Finite,
                )?;
            }
            check_inertia(&format!("link{j}_inertia"), &tensor(&link.inertia))?;
        }
        for c in 0..3 {
            check(
                &format!("gravity[{}]", c + 1),
                chain.gravity[c],
                Rule::Finite,
            )?;
        }
        Ok(ChainModel {
            placement_rotation: chain.joints.map(|j| rpy(&j.rpy)),
            placement_translation: chain.joints.map(|j| Vector3::from(j.xyz)),
            axis: chain
                .joints
                .map(|j| Unit::new_normalize(Vector3::from(j.axis))),
            mass: chain.links.map(|l| l.mass),
            com: chain.links.map(|l| Vector3::from(l.xyz)),
            inertia: chain.links.map(|l| {
                let r = rpy(&l.rpy);
                r * tensor(&l.inertia) * r.transpose()
            }),
            gravity: Vector3::from(chain.gravity),
        })
    }

    /// Each link's frame in the base frame at the joint angles `q`: its rotation and origin
    /// (joint i's origin), with joint i's axis there.
    fn frames(&self, q: &Vector3<f64>) -> [(Matrix3<f64>, Vector3<f64>, Vector3<f64>); 3] {
        let (mut rotation, mut position) = (Matrix3::identity(), Vector3::zeros());
        std::array::from_fn(|i| {
            position += rotation * self.placement_translation[i];
            let joint_frame = rotation * self.placement_rotation[i];
            let axis = joint_frame * self.axis[i].into_inner();
            rotation = joint_frame * Rotation3::from_axis_angle(&self.axis[i], q[i]).matrix();
            (rotation, position, axis)
        })
    }

    /// The point `local` of link 3's frame in the base frame at `q` (the tip, `tip_xyz`).
    pub fn point_of_last_link(&self, q: &Vector3<f64>, local: &Vector3<f64>) -> Vector3<f64> {
        let (rotation, origin, _) = self.frames(q)[2];
        origin + rotation * local
    }

    /// Whether every joint axis is parallel to the others (a planar chain: the tip's position
    /// then moves in a plane, and three joints set it with an angle, not a point in space).
    pub fn is_planar(&self) -> bool {
        let frames = self.frames(&Vector3::zeros());
        let z = frames[0].2;
        frames
            .iter()
            .all(|(_, _, axis)| axis.cross(&z).norm() < 1e-9)
    }

    /// The tip point `local` of link 3 and its Jacobian (column j: z_j × (p − o_j)) at `q`.
    fn tip_and_jacobian(
        &self,
        q: &Vector3<f64>,
        local: &Vector3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let frames = self.frames(q);
        let tip = frames[2].1 + frames[2].0 * local;
        let jacobian = Matrix3::from_columns(&frames.map(|(_, o, z)| z.cross(&(tip - o))));
        (tip, jacobian)
    }

    /// Joint angles that put the tip point `local` of link 3 at `goal` (docs/model.md §2.1): a
    /// damped Newton iteration from a grid of starts, every solution kept; `elbow` = +1 or −1
    /// picks the sign of θ3 (wrapped to (−π, π]), and among those the solution nearest `near`
    /// (the trajectory's start), each angle the turn of it nearest `near`'s. No closed form
    /// serves a general chain, hence the search.
    pub fn inverse_kinematics(
        &self,
        local: &Vector3<f64>,
        goal: &Vector3<f64>,
        elbow: f64,
        near: &Vector3<f64>,
    ) -> Result<Vector3<f64>, ChainUnreachable> {
        const STARTS: [f64; 4] = [-2.4, -0.8, 0.8, 2.4];
        let scale = 1.0 + goal.norm();
        let mut closest = f64::INFINITY;
        let mut best: Option<(f64, Vector3<f64>)> = None;
        let mut other_branch = false;
        let starts =
            (0..64).map(|n| Vector3::new(STARTS[n % 4], STARTS[(n / 4) % 4], STARTS[n / 16]));
        for start in std::iter::once(*near).chain(starts) {
            let (q, miss) = self.newton(local, goal, start);
            closest = closest.min(miss);
            if miss > 1e-12 * scale {
                continue;
            }
            if wrap(q[2]) * elbow.signum() < 0.0 {
                other_branch = true;
                continue;
            }
            // Each angle the turn of it nearest the start's: no needless unwinding.
            let q = Vector3::from_fn(|k, _| near[k] + wrap(q[k] - near[k]));
            let distance = (q - near).norm();
            if best.is_none_or(|(d, _)| distance < d) {
                best = Some((distance, q));
            }
        }
        best.map(|(_, q)| q).ok_or(ChainUnreachable {
            closest,
            other_branch,
        })
    }

    /// Damped Newton (Levenberg–Marquardt) on tip(q) = goal from `q`: the angles reached and
    /// the distance left.
    fn newton(
        &self,
        local: &Vector3<f64>,
        goal: &Vector3<f64>,
        mut q: Vector3<f64>,
    ) -> (Vector3<f64>, f64) {
        let (mut tip, mut jacobian) = self.tip_and_jacobian(&q, local);
        let mut miss = (goal - tip).norm();
        let mut damping = 1e-3;
        for _ in 0..200 {
            if miss <= 1e-14 * (1.0 + goal.norm()) {
                break;
            }
            let normal = jacobian.transpose() * jacobian + Matrix3::from_diagonal_element(damping);
            let Some(step) = normal
                .cholesky()
                .map(|c| c.solve(&(jacobian.transpose() * (goal - tip))))
            else {
                break;
            };
            let trial = q + step;
            let (trial_tip, trial_jacobian) = self.tip_and_jacobian(&trial, local);
            let trial_miss = (goal - trial_tip).norm();
            if trial_miss < miss {
                (q, tip, jacobian, miss) = (trial, trial_tip, trial_jacobian, trial_miss);
                damping = (damping * 0.1).max(1e-15);
            } else {
                damping *= 10.0;
                if damping > 1e6 {
                    break;
                }
            }
        }
        (q, miss)
    }

    /// The kinematics and Jacobians at the joint angles `q`.
    pub fn data(&self, q: &Vector3<f64>) -> ChainData {
        let frames = self.frames(q);
        let axis = frames.map(|(_, _, z)| z);
        let origin = frames.map(|(_, o, _)| o);
        let com = std::array::from_fn(|i| frames[i].1 + frames[i].0 * self.com[i]);
        let inertia = std::array::from_fn(|i| {
            let rotation = frames[i].0;
            rotation * self.inertia[i] * rotation.transpose()
        });
        // J_vi's column j ≤ i: z_j × (c_i − o_j); J_ωi's: z_j.
        let jv = std::array::from_fn(|i| {
            Matrix3::from_fn(|r, j| {
                if j <= i {
                    axis[j].cross(&(com[i] - origin[j]))[r]
                } else {
                    0.0
                }
            })
        });
        let jw =
            std::array::from_fn(|i| Matrix3::from_fn(|r, j| if j <= i { axis[j][r] } else { 0.0 }));
        ChainData {
            axis,
            com,
            inertia,
            jv,
            jw,
        }
    }

    /// M(q), symmetric positive definite (rigid links only).
    pub fn mass_matrix(&self, data: &ChainData) -> Matrix3<f64> {
        (0..3).fold(Matrix3::zeros(), |m, i| {
            m + self.mass[i] * data.jv[i].transpose() * data.jv[i]
                + data.jw[i].transpose() * data.inertia[i] * data.jw[i]
        })
    }

    /// ∂M/∂q_k for k = 0, 1, 2.
    fn mass_matrix_derivatives(&self, data: &ChainData) -> [Matrix3<f64>; 3] {
        std::array::from_fn(|k| {
            let mut dm = Matrix3::zeros();
            for i in k..3 {
                let (djv, djw) = data.jacobian_derivatives(i, k);
                let a = self.mass[i] * data.jv[i].transpose() * djv;
                let inertia_rate =
                    skew(&data.axis[k]) * data.inertia[i] - data.inertia[i] * skew(&data.axis[k]);
                let b = data.jw[i].transpose() * data.inertia[i] * djw;
                dm += a
                    + a.transpose()
                    + b
                    + b.transpose()
                    + data.jw[i].transpose() * inertia_rate * data.jw[i];
            }
            dm
        })
    }

    /// C(q, q̇) in the Christoffel form: Ṁ − 2C is skew-symmetric.
    pub fn coriolis_matrix(&self, data: &ChainData, qd: &Vector3<f64>) -> Matrix3<f64> {
        let dm = self.mass_matrix_derivatives(data);
        Matrix3::from_fn(|i, j| {
            (0..3)
                .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k])
                .sum()
        })
    }

    /// G(q) = ∂V/∂q, V = −Σ m_i gᵀ c_i.
    pub fn gravity(&self, data: &ChainData) -> Vector3<f64> {
        (0..3).fold(Vector3::zeros(), |g, i| {
            g - self.mass[i] * data.jv[i].transpose() * self.gravity
        })
    }

    /// ∂G/∂q, the gravity's stiffness (symmetric: it is V's Hessian).
    pub fn gravity_jacobian(&self, data: &ChainData) -> Matrix3<f64> {
        let mut k_g = Matrix3::zeros();
        for k in 0..3 {
            for i in k..3 {
                let (djv, _) = data.jacobian_derivatives(i, k);
                k_g.set_column(
                    k,
                    &(k_g.column(k) - self.mass[i] * djv.transpose() * self.gravity),
                );
            }
        }
        k_g
    }

    /// G̃(q) with G(q) = G(0) + G̃(q) q exactly: the mean-value integral ∫₀¹ ∂G/∂q(s q) ds by
    /// Gauss–Legendre quadrature (docs/model.md §8). G(0) is then a known term, as the command.
    pub fn gravity_secant(&self, q: &Vector3<f64>) -> Matrix3<f64> {
        GAUSS_LEGENDRE
            .iter()
            .fold(Matrix3::zeros(), |sum, &(node, weight)| {
                sum + weight * self.gravity_jacobian(&self.data(&(node * q)))
            })
    }

    /// Each link's ten standard inertial parameters, the quantities its dynamics are linear in:
    /// [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] with c the centre of mass and
    /// I the tensor about the link frame's origin, in that frame (Pinocchio's order), link by link.
    pub fn standard_parameters(&self) -> StandardParameters {
        let mut pi = StandardParameters::zeros();
        for i in 0..3 {
            let (m, c) = (self.mass[i], self.com[i]);
            let origin =
                self.inertia[i] + m * (c.dot(&c) * Matrix3::identity() - c * c.transpose());
            let values = [
                m,
                m * c[0],
                m * c[1],
                m * c[2],
                origin[(0, 0)],
                origin[(0, 1)],
                origin[(1, 1)],
                origin[(0, 2)],
                origin[(1, 2)],
                origin[(2, 2)],
            ];
            pi.fixed_rows_mut::<10>(10 * i).copy_from_slice(&values);
        }
        pi
    }

    /// The joint torque regressor Y(q, q̇, q̈), τ = M q̈ + C q̇ + G = Y π with π the standard
    /// parameters ([`ChainModel::standard_parameters`]; the identification's model, docs/model.md
    /// §14): Newton–Euler about each link frame's origin, linear in (m, m c, I), with each
    /// parameter alone. Pinocchio's `computeJointTorqueRegressor` is its reference (a test).
    pub fn regressor(&self, q: &Vector3<f64>, qd: &Vector3<f64>, qdd: &Vector3<f64>) -> Regressor {
        let frames = self.frames(q);
        // Each link's angular velocity and acceleration, and its origin's acceleration, gravity
        // as the base's upward acceleration.
        let (mut omega, mut alpha) = (Vector3::zeros(), Vector3::zeros());
        let mut accel = -self.gravity;
        let mut previous = Vector3::zeros();
        let mut motion = [(Vector3::zeros(), Vector3::zeros(), Vector3::zeros()); 3];
        for (j, (_, origin, axis)) in frames.iter().enumerate() {
            let arm = origin - previous;
            accel += alpha.cross(&arm) + omega.cross(&omega.cross(&arm));
            let spin = axis * qd[j];
            alpha += axis * qdd[j] + omega.cross(&spin);
            omega += spin;
            previous = *origin;
            motion[j] = (omega, alpha, accel);
        }
        let mut y = Regressor::zeros();
        for (j, &(omega, alpha, accel)) in motion.iter().enumerate() {
            let rotation = frames[j].0;
            for p in 0..10 {
                let (mass, first, second) = unit_parameter(p);
                let h = rotation * first;
                let inertia = rotation * second * rotation.transpose();
                let force = mass * accel + alpha.cross(&h) + omega.cross(&omega.cross(&h));
                let moment = inertia * alpha + omega.cross(&(inertia * omega)) + h.cross(&accel);
                for (i, (_, origin, axis)) in frames.iter().enumerate().take(j + 1) {
                    y[(i, 10 * j + p)] = axis.dot(&(moment + (frames[j].1 - origin).cross(&force)));
                }
            }
        }
        y
    }

    /// The momentum form's regressors at (q, q̇) (docs/model.md §14): the generalized momentum
    /// ∂T/∂q̇ = M q̇ = P π and the force G − ∂T/∂q = F π, so that the equations of motion
    /// integrated over [t_a, t_b] read Δ(P π) + ∫ F π dt + ∫ D q̇ dt = ∫ τ dt, with no
    /// acceleration. Per link j and parameter alone, its linear momentum p = m v + ω × h and its
    /// angular momentum about its origin l = I ω + h × v (h the first moment, v its origin's
    /// velocity); then, for joint i ≤ j with z_i through o_i, the momentum is z_i · (l + (o_j − o_i)
    /// × p) and ∂T/∂q_i = z_i · (H × ω_i + p × v_i), H that angular momentum about o_i: turning
    /// joint i turns the subtree's momentum against the motion of link i − 1.
    pub fn momentum_regressor(
        &self,
        q: &Vector3<f64>,
        qd: &Vector3<f64>,
    ) -> (Regressor, Regressor) {
        let frames = self.frames(q);
        // Each link's angular velocity and its origin's velocity.
        let (mut omega, mut velocity) = (Vector3::zeros(), Vector3::zeros());
        let mut previous = Vector3::zeros();
        let motion: [(Vector3<f64>, Vector3<f64>); 3] = std::array::from_fn(|j| {
            let (_, origin, axis) = frames[j];
            velocity += omega.cross(&(origin - previous));
            omega += axis * qd[j];
            previous = origin;
            (omega, velocity)
        });
        let (mut momentum, mut force) = (Regressor::zeros(), Regressor::zeros());
        for (j, &(omega, velocity)) in motion.iter().enumerate() {
            let (rotation, origin_j, _) = frames[j];
            for p in 0..10 {
                let (mass, first, second) = unit_parameter(p);
                let h = rotation * first;
                let inertia = rotation * second * rotation.transpose();
                let linear = mass * velocity + omega.cross(&h);
                let angular = inertia * omega + h.cross(&velocity);
                // Gravity's force and moment about the link's origin (G = ∂V/∂q).
                let (weight, weight_moment) = (-mass * self.gravity, -h.cross(&self.gravity));
                for (i, &(_, origin_i, axis)) in frames.iter().enumerate().take(j + 1) {
                    let arm = origin_j - origin_i;
                    let about_joint = angular + arm.cross(&linear);
                    let (omega_i, velocity_i) = motion[i];
                    let stiffness =
                        axis.dot(&(about_joint.cross(&omega_i) + linear.cross(&velocity_i)));
                    momentum[(i, 10 * j + p)] = axis.dot(&about_joint);
                    force[(i, 10 * j + p)] =
                        axis.dot(&(weight_moment + arm.cross(&weight))) - stiffness;
                }
            }
        }
        (momentum, force)
    }

    /// Kinetic energy ½ q̇ᵀ M q̇ of the links.
    pub fn kinetic_energy(&self, data: &ChainData, qd: &Vector3<f64>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(data) * qd))
    }

    /// Potential energy V = −Σ m_i gᵀ c_i, zero with every centre of mass at the base.
    pub fn potential_energy(&self, data: &ChainData) -> f64 {
        -(0..3)
            .map(|i| self.mass[i] * self.gravity.dot(&data.com[i]))
            .sum::<f64>()
    }
}

/// The standard parameters of the three links, ten a link (docs/model.md §14).
pub type StandardParameters = SVector<f64, 30>;
/// The joint torque regressor: τ = Y π.
pub type Regressor = SMatrix<f64, 3, 30>;

/// Standard parameter `p` of a link alone: its mass, first moment and tensor about the origin.
fn unit_parameter(p: usize) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let entry = |r: usize, c: usize| {
        Matrix3::from_fn(|i, j| {
            if (i, j) == (r, c) || (i, j) == (c, r) {
                1.0
            } else {
                0.0
            }
        })
    };
    match p {
        0 => (1.0, Vector3::zeros(), Matrix3::zeros()),
        1..=3 => (
            0.0,
            Vector3::from_fn(|i, _| if i == p - 1 { 1.0 } else { 0.0 }),
            Matrix3::zeros(),
        ),
        // I_xx, I_xy, I_yy, I_xz, I_yz, I_zz
        _ => {
            let (r, c) = [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)][p - 4];
            (0.0, Vector3::zeros(), entry(r, c))
        }
    }
}

/// An angle wrapped to (−π, π].
fn wrap(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(std::f64::consts::TAU);
    if wrapped > std::f64::consts::PI {
        wrapped - std::f64::consts::TAU
    } else {
        wrapped
    }
}

/// Why a chain's Cartesian goal has no joint solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainUnreachable {
    /// The least distance of the tip from the goal that the search found [m].
    pub closest: f64,
    /// Whether the goal is reached on the other branch (the other sign of θ3).
    pub other_branch: bool,
}

impl std::fmt::Display for ChainUnreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.other_branch {
            write!(f, "the goal is reached only with the other sign of theta3: set elbow to the other sign")
        } else {
            write!(
                f,
                "the goal is out of reach: the tip comes no closer to it than {:.4} m",
                self.closest
            )
        }
    }
}

/// The work of one configuration, in the base frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainData {
    /// The joints' unit axes z_j.
    axis: [Vector3<f64>; 3],
    /// The links' centres of mass c_i.
    com: [Vector3<f64>; 3],
    /// The links' inertias about their centres of mass.
    inertia: [Matrix3<f64>; 3],
    /// J_vi, ċ_i = J_vi q̇ (columns beyond i zero).
    jv: [Matrix3<f64>; 3],
    /// J_ωi, ω_i = J_ωi q̇.
    jw: [Matrix3<f64>; 3],
}

impl ChainData {
    /// ∂J_vi/∂q_k and ∂J_ωi/∂q_k (k ≤ i; joint k turns everything beyond it rigidly):
    /// column j of ∂J_vi is z_k × J_vi[j] for k ≤ j, z_j × J_vi[k] for j < k; column j of
    /// ∂J_ωi is z_k × z_j for k < j.
    fn jacobian_derivatives(&self, i: usize, k: usize) -> (Matrix3<f64>, Matrix3<f64>) {
        let z_k = self.axis[k];
        let mut djv = Matrix3::zeros();
        let mut djw = Matrix3::zeros();
        for j in 0..=i {
            let column = if k <= j {
                z_k.cross(&self.jv[i].column(j).into_owned())
            } else {
                self.axis[j].cross(&self.jv[i].column(k).into_owned())
            };
            djv.set_column(j, &column);
            if k < j {
                djw.set_column(j, &z_k.cross(&self.axis[j]));
            }
        }
        (djv, djw)
    }
}

/// Nodes and weights of the 12-point Gauss–Legendre rule on [0, 1] (exact for polynomials of
/// degree 23; ∂G/∂q(s q) is a trigonometric polynomial in s of frequency at most Σ|q_k|, and a
/// test holds the secant to 1e-12 relative for angles up to ±π each).
const GAUSS_LEGENDRE: [(f64, f64); 12] = gauss_legendre_12();

/// The 12-point rule on [0, 1] from the classical nodes on [−1, 1] (Abramowitz & Stegun 25.4).
const fn gauss_legendre_12() -> [(f64, f64); 12] {
    const HALF: [(f64, f64); 6] = [
        (0.125_233_408_511_468_9, 0.249_147_045_813_402_8),
        (0.367_831_498_998_180_2, 0.233_492_536_538_354_8),
        (0.587_317_954_286_617_5, 0.203_167_426_723_065_9),
        (0.769_902_674_194_304_7, 0.160_078_328_543_346_2),
        (0.904_117_256_370_474_9, 0.106_939_325_995_318_4),
        (0.981_560_634_246_719_2, 0.047_175_336_386_511_83),
    ];
    let mut rule = [(0.0, 0.0); 12];
    let mut k = 0;
    while k < 6 {
        let (x, w) = HALF[k];
        rule[2 * k] = (0.5 * (1.0 - x), 0.5 * w);
        rule[2 * k + 1] = (0.5 * (1.0 + x), 0.5 * w);
        k += 1;
    }
    rule
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ArmParams;

    /// A spatial arm with nothing aligned: tilted placements, oblique axes, full tensors with
    /// products of inertia, off-axis centres of mass, gravity oblique.
    pub(crate) fn oblique_chain() -> Chain {
        Chain {
            joints: [
                Joint {
                    xyz: [0.01, -0.02, 0.1],
                    rpy: [0.1, -0.2, 0.3],
                    axis: [0.0, 0.0, 1.0],
                },
                Joint {
                    xyz: [0.03, 0.05, 0.2],
                    rpy: [1.2, 0.1, -0.4],
                    axis: [0.3, 1.0, -0.2],
                },
                Joint {
                    xyz: [0.25, -0.01, 0.02],
                    rpy: [-0.3, 0.5, 0.2],
                    axis: [1.0, 0.2, 0.6],
                },
            ],
            links: [
                Inertial {
                    mass: 1.3,
                    xyz: [0.02, 0.01, 0.08],
                    rpy: [0.2, 0.0, -0.1],
                    inertia: [0.012, 0.001, -0.0005, 0.010, 0.0008, 0.006],
                },
                Inertial {
                    mass: 0.8,
                    xyz: [0.12, 0.02, -0.01],
                    rpy: [0.0, 0.3, 0.1],
                    inertia: [0.002, -0.0003, 0.0002, 0.009, 0.0001, 0.008],
                },
                Inertial {
                    mass: 0.4,
                    xyz: [0.07, -0.015, 0.03],
                    rpy: [-0.4, 0.2, 0.7],
                    inertia: [0.001, 0.0001, 0.0, 0.003, -0.0002, 0.0028],
                },
            ],
            gravity: [0.5, -1.0, -9.7],
        }
    }

    pub(crate) fn states() -> Vec<(Vector3<f64>, Vector3<f64>)> {
        (0..40)
            .map(|n| {
                let x = n as f64;
                (
                    Vector3::new(
                        (1.3 * x).sin() * 3.1,
                        (0.7 * x).cos() * 2.9,
                        (2.1 * x).sin() * 3.1,
                    ),
                    Vector3::new((0.4 * x).cos() * 5.0, (1.9 * x).sin() * 4.0, x.cos() * 6.0),
                )
            })
            .collect()
    }

    fn model() -> ChainModel {
        ChainModel::new(&oblique_chain()).unwrap()
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        let m = model();
        for (q, _) in states() {
            let mass = m.mass_matrix(&m.data(&q));
            assert!((mass - mass.transpose()).norm() < 1e-15);
            assert!(mass.symmetric_eigenvalues().min() > 0.0);
        }
    }

    #[test]
    fn mass_matrix_derivatives_match_finite_differences() {
        let m = model();
        for (q, _) in states() {
            let exact = m.mass_matrix_derivatives(&m.data(&q));
            for (k, exact_k) in exact.iter().enumerate() {
                let e = Vector3::from_fn(|i, _| if i == k { 1e-6 } else { 0.0 });
                let fd =
                    (m.mass_matrix(&m.data(&(q + e))) - m.mass_matrix(&m.data(&(q - e)))) / 2e-6;
                assert!((fd - exact_k).norm() < 1e-8, "{fd} {exact_k}");
            }
        }
    }

    #[test]
    fn coriolis_is_the_christoffel_form() {
        let m = model();
        crate::testing::assert_christoffel(
            |q| m.mass_matrix(&m.data(q)),
            |q, qd| m.coriolis_matrix(&m.data(q), qd),
            &states(),
        );
    }

    #[test]
    fn gravity_is_the_gradient_of_the_potential_and_its_jacobian_exact() {
        let m = model();
        for (q, _) in states() {
            let data = m.data(&q);
            let k_g = m.gravity_jacobian(&data);
            assert!(
                (k_g - k_g.transpose()).norm() < 1e-12,
                "V's Hessian is symmetric"
            );
            for k in 0..3 {
                let e = Vector3::from_fn(|i, _| if i == k { 1e-6 } else { 0.0 });
                let fd = (m.potential_energy(&m.data(&(q + e)))
                    - m.potential_energy(&m.data(&(q - e))))
                    / 2e-6;
                assert!((fd - m.gravity(&data)[k]).abs() < 1e-8);
                let fd_g = (m.gravity(&m.data(&(q + e))) - m.gravity(&m.data(&(q - e)))) / 2e-6;
                assert!((fd_g - k_g.column(k)).norm() < 1e-7);
            }
        }
    }

    #[test]
    fn gravity_secant_factorises_gravity_from_its_value_at_zero() {
        let m = model();
        let g0 = m.gravity(&m.data(&Vector3::zeros()));
        for (q, _) in states() {
            let g = m.gravity(&m.data(&q));
            let diff = g0 + m.gravity_secant(&q) * q - g;
            assert!(diff.norm() < 1e-12 * g.norm().max(g0.norm()), "{diff}");
        }
    }

    #[test]
    fn energy_is_conserved_without_torques() {
        // M q̈ = −C q̇ − G, integrated with a fine RK4: T + V constant.
        let m = model();
        let accel = |q: &Vector3<f64>, qd: &Vector3<f64>| {
            let data = m.data(q);
            m.mass_matrix(&data)
                .cholesky()
                .unwrap()
                .solve(&(-m.coriolis_matrix(&data, qd) * qd - m.gravity(&data)))
        };
        let energy = |q: &Vector3<f64>, qd: &Vector3<f64>| {
            let data = m.data(q);
            m.kinetic_energy(&data, qd) + m.potential_energy(&data)
        };
        let (mut q, mut qd) = (Vector3::new(0.3, -0.8, 1.1), Vector3::new(1.0, 0.5, -2.0));
        let e0 = energy(&q, &qd);
        let h = 1e-4;
        for _ in 0..5000 {
            let k1 = (qd, accel(&q, &qd));
            let k2 = (
                qd + 0.5 * h * k1.1,
                accel(&(q + 0.5 * h * k1.0), &(qd + 0.5 * h * k1.1)),
            );
            let k3 = (
                qd + 0.5 * h * k2.1,
                accel(&(q + 0.5 * h * k2.0), &(qd + 0.5 * h * k2.1)),
            );
            let k4 = (qd + h * k3.1, accel(&(q + h * k3.0), &(qd + h * k3.1)));
            q += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            qd += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        assert!((energy(&q, &qd) - e0).abs() < 1e-9 * e0.abs().max(1.0));
    }

    #[test]
    fn the_planar_arm_as_a_chain_is_the_closed_form() {
        use crate::arm::ArmDynamics;
        // Links that differ, so that no index is confused with another.
        let arm = ArmParams {
            m: [0.31, 0.22, 0.17],
            l: [0.19, 0.15, 0.12],
            cm: [0.45, 0.55, 0.6],
            inertia: [9e-4, 5e-4, 2e-4],
            ..ArmParams::default()
        };
        let planar = ArmDynamics::bare(&arm);
        let chain = ChainModel::new(&Chain::planar(&arm)).unwrap();
        let close = |a: Matrix3<f64>, b: Matrix3<f64>| (a - b).norm() <= 1e-12 * b.norm().max(1e-3);
        for (q, qd) in states() {
            let data = chain.data(&q);
            assert!(close(chain.mass_matrix(&data), planar.mass_matrix(&q)));
            assert!(close(
                chain.coriolis_matrix(&data, &qd),
                planar.coriolis_matrix(&q, &qd)
            ));
            let g = planar.gravity(&q);
            assert!((chain.gravity(&data) - g).norm() <= 1e-12 * g.norm());
            assert!(close(chain.gravity_secant(&q), planar.gravity_sdc(&q)));
            assert!((chain.potential_energy(&data) - planar.potential_energy(&q)).abs() <= 1e-13);
        }
    }

    #[test]
    fn inverse_kinematics_puts_the_tip_at_the_goal_on_the_branch_asked() {
        let m = model();
        let tip = Vector3::new(0.1, 0.02, -0.03);
        assert!(!m.is_planar());
        for (q, _) in states().into_iter().take(12) {
            let goal = m.point_of_last_link(&q, &tip);
            for elbow in [1.0, -1.0] {
                match m.inverse_kinematics(&tip, &goal, elbow, &Vector3::zeros()) {
                    Ok(back) => {
                        assert!(back[2] * elbow >= 0.0, "θ3 = {} for elbow {elbow}", back[2]);
                        let reached = m.point_of_last_link(&back, &tip);
                        assert!((reached - goal).norm() < 1e-12, "{reached} {goal}");
                    }
                    // Only where the pose's own branch is the other one.
                    Err(e) => assert!(
                        e.other_branch && q[2].rem_euclid(std::f64::consts::TAU) != 0.0,
                        "{e}"
                    ),
                }
            }
            // The pose's own branch always has a solution, the pose itself among them.
            let own = if q[2].sin() >= 0.0 { 1.0 } else { -1.0 };
            let back = m.inverse_kinematics(&tip, &goal, own, &q).unwrap();
            assert!((m.point_of_last_link(&back, &tip) - goal).norm() < 1e-12);
        }
        let far = Vector3::new(3.0, 0.0, 0.0);
        let e = m
            .inverse_kinematics(&tip, &far, 1.0, &Vector3::zeros())
            .unwrap_err();
        assert!(!e.other_branch && e.closest > 2.0, "{e}");
        assert!(e.to_string().contains("out of reach"), "{e}");
        assert!(ChainModel::new(&Chain::planar(&ArmParams::default()))
            .unwrap()
            .is_planar());
    }

    #[test]
    fn the_regressor_times_the_standard_parameters_is_the_inverse_dynamics() {
        // Newton–Euler against M q̈ + C q̇ + G of the Jacobians' path: two derivations.
        let m = model();
        let pi = m.standard_parameters();
        for (n, (q, qd)) in states().into_iter().enumerate() {
            let qdd = Vector3::new((n as f64).sin() * 3.0, (0.3 * n as f64).cos() * 2.0, -1.5);
            let data = m.data(&q);
            let want =
                m.mass_matrix(&data) * qdd + m.coriolis_matrix(&data, &qd) * qd + m.gravity(&data);
            let got = m.regressor(&q, &qd, &qdd) * pi;
            assert!(
                (got - want).norm() <= 1e-12 * want.norm().max(1.0),
                "{got} {want}"
            );
        }
    }

    #[test]
    fn the_momentum_regressors_are_the_momentum_and_the_lagrangian_force() {
        // P π = M q̇; F π = G − ∂T/∂q with ∂T/∂q = Ṁ q̇ − C q̇ (the Christoffel form), and by
        // central differences of the kinetic energy: two derivations each.
        let m = model();
        let pi = m.standard_parameters();
        for (q, qd) in states() {
            let data = m.data(&q);
            let (p, f) = m.momentum_regressor(&q, &qd);
            let momentum = m.mass_matrix(&data) * qd;
            assert!((p * pi - momentum).norm() <= 1e-12 * momentum.norm().max(1.0));
            let dm = m.mass_matrix_derivatives(&data);
            let m_dot = (0..3).fold(Matrix3::zeros(), |sum, k| sum + dm[k] * qd[k]);
            let dt_dq = m_dot * qd - m.coriolis_matrix(&data, &qd) * qd;
            let want = m.gravity(&data) - dt_dq;
            assert!(
                (f * pi - want).norm() <= 1e-12 * want.norm().max(1.0),
                "{} {want}",
                f * pi
            );
            let step = 1e-6;
            let numeric = Vector3::from_fn(|k, _| {
                let shifted = |s: f64| {
                    let mut at = q;
                    at[k] += s;
                    m.kinetic_energy(&m.data(&at), &qd)
                };
                (shifted(step) - shifted(-step)) / (2.0 * step)
            });
            assert!((numeric - dt_dq).norm() <= 1e-7 * dt_dq.norm().max(1.0));
        }
    }

    #[test]
    fn the_rule_integrates_polynomials_of_degree_23_exactly() {
        for degree in 0..24 {
            let sum: f64 = GAUSS_LEGENDRE
                .iter()
                .map(|&(x, w)| w * x.powi(degree))
                .sum();
            let exact = 1.0 / (degree as f64 + 1.0);
            assert!((sum - exact).abs() < 1e-15, "degree {degree}: {sum}");
        }
    }

    #[test]
    fn a_non_physical_description_is_refused_by_name() {
        let refused = |edit: &dyn Fn(&mut Chain)| {
            let mut chain = oblique_chain();
            edit(&mut chain);
            ChainModel::new(&chain).unwrap_err().name
        };
        assert_eq!(refused(&|c| c.links[1].mass = -0.1), "link2_mass");
        assert_eq!(refused(&|c| c.joints[2].axis = [0.0; 3]), "joint3_axis");
        assert_eq!(refused(&|c| c.joints[0].xyz[1] = f64::NAN), "joint1_xyz[2]");
        // A rod heavier across than along: izz above ixx + iyy.
        assert_eq!(
            refused(&|c| c.links[0].inertia = [0.001, 0.0, 0.0, 0.001, 0.0, 0.003]),
            "link1_inertia"
        );
        assert_eq!(
            refused(&|c| c.links[2].inertia = [0.001, 0.0, 0.0, -0.001, 0.0, 0.001]),
            "link3_inertia"
        );
        // A thin rod along z (its moment about z zero, the other two equal) is a body.
        let mut rod = oblique_chain();
        rod.links[0].inertia = [0.002, 0.0, 0.0, 0.002, 0.0, 0.0];
        ChainModel::new(&rod).unwrap();
    }
}
