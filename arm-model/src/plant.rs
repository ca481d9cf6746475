//! The complete plant: arm plus (optionally) three gearmotors, as one first-order ODE.
//!
//! State x = [θ1, θ2, θ3, θ̇1, θ̇2, θ̇3, i1, i2, i3] (this internal order groups the vectors; the
//! thesis order [θ1, θ̇1, θ2, …] is used only at the controller's interface). With ideal torque
//! input the currents stay zero and the rotors are not modelled (docs/model.md §3, last item).

use crate::arm::ArmDynamics;
use crate::kinematics::{tip_pose, TipPose};
use crate::params::{ParamError, PlantParams, Structure};
use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

pub const STATE_LEN: usize = 9;
pub type PlantState = SVector<f64, STATE_LEN>;

/// What drives the joints (docs/interface.md `actuator_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Actuation {
    /// DC gearmotors driven by terminal voltages (`actuator_mode` = 0).
    Motors,
    /// Ideal joint torques (`actuator_mode` = 1).
    Torques,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plant {
    params: PlantParams,
    dynamics: ArmDynamics,
    actuation: Actuation,
    /// A constant load torque on each joint, added to what the actuators deliver (a known
    /// disturbance, for tests of its rejection).
    load: Vector3<f64>,
}

/// ẋ where an integration ended, kept to start the next one and for the outputs there: the last
/// right-hand side Dormand–Prince evaluates is at the state it returns (its first-same-as-last
/// stage), and in motor mode a new input (the voltages) changes only di/dt, not the arm's
/// dynamics, which are the right-hand side's cost. It answers only for the same plant and state,
/// bit for bit, so it changes no result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownRate {
    plant: Plant,
    x: PlantState,
    input: Vector3<f64>,
    dx: PlantState,
}

impl KnownRate {
    /// ẋ = `dx` of `plant` at `x` under `input`.
    pub fn new(plant: &Plant, x: &PlantState, input: &Vector3<f64>, dx: &PlantState) -> Self {
        KnownRate {
            plant: *plant,
            x: *x,
            input: *input,
            dx: *dx,
        }
    }

    /// ẋ of `plant` at `x` under `input` (= `plant.derivative(x, input)`), if this rate gives
    /// it without the arm's dynamics.
    pub fn derivative(
        &self,
        plant: &Plant,
        x: &PlantState,
        input: &Vector3<f64>,
    ) -> Option<PlantState> {
        if self.plant != *plant || self.x != *x {
            return None;
        }
        if self.input == *input {
            return Some(self.dx);
        }
        match plant.actuation {
            Actuation::Motors => {
                let mut dx = self.dx;
                dx.fixed_rows_mut::<3>(6)
                    .copy_from(&plant.current_rates(x, input));
                Some(dx)
            }
            Actuation::Torques => None,
        }
    }
}

pub fn theta(x: &PlantState) -> Vector3<f64> {
    x.fixed_rows::<3>(0).into_owned()
}

pub fn omega(x: &PlantState) -> Vector3<f64> {
    x.fixed_rows::<3>(3).into_owned()
}

pub fn current(x: &PlantState) -> Vector3<f64> {
    x.fixed_rows::<3>(6).into_owned()
}

/// The state at rest-free initial conditions: given angles and speeds, zero currents.
pub fn initial_state(theta0: &Vector3<f64>, omega0: &Vector3<f64>) -> PlantState {
    let mut x = PlantState::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(theta0);
    x.fixed_rows_mut::<3>(3).copy_from(omega0);
    x
}

impl Plant {
    /// Validates the parameters and precomputes the dynamics.
    pub fn new(params: PlantParams, actuation: Actuation) -> Result<Self, ParamError> {
        let motors = (actuation == Actuation::Motors).then_some(&params.motors);
        let dynamics = ArmDynamics::new(&params, motors)?;
        Ok(Plant {
            params,
            dynamics,
            actuation,
            load: Vector3::zeros(),
        })
    }

    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn dynamics(&self) -> &ArmDynamics {
        &self.dynamics
    }

    pub fn actuation(&self) -> Actuation {
        self.actuation
    }

    /// The plant with a constant load torque `load` on the joints.
    pub fn with_load(mut self, load: Vector3<f64>) -> Self {
        self.load = load;
        self
    }

    pub fn load(&self) -> &Vector3<f64> {
        &self.load
    }

    /// Terminal voltages after saturation (zero when the motors are not modelled).
    pub fn applied_voltage(&self, input: &Vector3<f64>) -> Vector3<f64> {
        match self.actuation {
            Actuation::Motors => Vector3::from_fn(|k, _| self.params.motors[k].saturate(input[k])),
            Actuation::Torques => Vector3::zeros(),
        }
    }

    /// Torque delivered to the joints: N K_m i from the motors, or the torque input itself.
    pub fn joint_torque(&self, x: &PlantState, input: &Vector3<f64>) -> Vector3<f64> {
        match self.actuation {
            Actuation::Motors => {
                Vector3::from_fn(|k, _| self.params.motors[k].joint_torque(x[6 + k]))
            }
            Actuation::Torques => *input,
        }
    }

    /// ẋ for a constant input: the voltages V (saturated here) or the joint torques τ. Returns
    /// NaN entries only if M is not positive definite, which validated parameters exclude.
    pub fn derivative(&self, x: &PlantState, input: &Vector3<f64>) -> PlantState {
        let (q, w) = (theta(x), omega(x));
        let tau = self.joint_torque(x, input) + self.load;
        let acc = self
            .dynamics
            .acceleration(&q, &w, &tau)
            .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        let mut dx = PlantState::zeros();
        dx.fixed_rows_mut::<3>(0).copy_from(&w);
        dx.fixed_rows_mut::<3>(3).copy_from(&acc);
        if self.actuation == Actuation::Motors {
            dx.fixed_rows_mut::<3>(6)
                .copy_from(&self.current_rates(x, input));
        }
        dx
    }

    /// di/dt of the motors at `x` under the voltages `input` (saturated here).
    fn current_rates(&self, x: &PlantState, input: &Vector3<f64>) -> Vector3<f64> {
        let v = self.applied_voltage(input);
        Vector3::from_fn(|k, _| self.params.motors[k].current_rate(v[k], x[6 + k], x[3 + k]))
    }

    /// Total mechanical energy T + V [J], the rotors' kinetic energy included when modelled.
    pub fn energy(&self, x: &PlantState) -> f64 {
        let q = theta(x);
        self.dynamics.kinetic_energy(&q, &omega(x)) + self.dynamics.potential_energy(&q)
    }

    /// The tip: the planar arm's pose (docs/model.md §1), or a chain's `tip_xyz` point of link
    /// 3 in the base frame (its orientation angle is the planar arm's only: 0).
    pub fn tip(&self, x: &PlantState) -> TipPose {
        match self.params.structure {
            Structure::Planar => tip_pose(&self.params.arm, &theta(x)),
            Structure::Chain => {
                let p = self
                    .dynamics
                    .chain_model()
                    .map_or_else(Vector3::zeros, |chain| {
                        chain.point_of_last_link(&theta(x), &self.params.chain.tip_xyz.into())
                    });
                TipPose {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                    phi: 0.0,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ode::{Dopri5, Tolerance};

    const TIGHT: Tolerance = Tolerance {
        rel: 1e-12,
        abs: 1e-13,
        max_steps: 10_000_000,
    };

    fn swing(plant: &Plant, x: &mut PlantState, seconds: f64) {
        let f = |_t: f64, x: &PlantState| plant.derivative(x, &Vector3::zeros());
        Dopri5::default()
            .integrate(f, 0.0, x, seconds, &TIGHT)
            .unwrap();
    }

    #[test]
    fn energy_is_conserved_without_dissipation() {
        let mut p = PlantParams::default();
        p.arm.mu = [0.0; 3];
        let plant = Plant::new(p, Actuation::Torques).unwrap();
        let mut x = initial_state(&Vector3::new(0.4, -0.9, 1.3), &Vector3::new(1.0, 0.0, -2.0));
        let e0 = plant.energy(&x);
        swing(&plant, &mut x, 5.0);
        let drift = ((plant.energy(&x) - e0) / e0.abs()).abs();
        println!("relative energy drift over 5 s: {drift:e}");
        assert!(drift <= 1e-8, "relative energy drift {drift:e}");
    }

    #[test]
    fn the_default_chain_is_the_planar_arm() {
        // structure = 1 with every chain parameter at its default (the thesis's arm in URDF's
        // frame, scenarios/arms/thesis.urdf): the same motion as structure = 0, and the same tip
        // (the planar plane x-y is the chain's x-z).
        let chain = PlantParams {
            structure: Structure::Chain,
            ..PlantParams::default()
        };
        for actuation in [Actuation::Torques, Actuation::Motors] {
            let planar = Plant::new(PlantParams::default(), actuation).unwrap();
            let general = Plant::new(chain, actuation).unwrap();
            let start = initial_state(&Vector3::new(0.4, -0.9, 1.3), &Vector3::new(1.0, 0.0, -2.0));
            let (mut a, mut b) = (start, start);
            swing(&planar, &mut a, 1.0);
            swing(&general, &mut b, 1.0);
            assert!((a - b).amax() < 1e-9, "{a} {b}");
            let (p, g) = (planar.tip(&a), general.tip(&a));
            assert!((p.x - g.x).abs() < 1e-15 && (p.y - g.z).abs() < 1e-15 && g.y.abs() < 1e-15);
            assert!((planar.energy(&a) - general.energy(&a)).abs() < 1e-12);
        }
    }

    #[test]
    fn each_quantity_has_one_way_to_be_set() {
        let mut p = PlantParams::default();
        p.chain.link2_com[1] = 0.01;
        let e = p.validate().unwrap_err();
        assert_eq!(e.name, "link2_com[2]");
        assert!(e.to_string().contains("structure = 0"), "{e}");
        let mut p = PlantParams {
            structure: Structure::Chain,
            ..PlantParams::default()
        };
        p.arm.mu[2] = 0.2;
        let e = p.validate().unwrap_err();
        assert_eq!(e.name, "mu[3]");
        assert!(e.to_string().contains("structure = 1"), "{e}");
        p.arm.mu[2] = PlantParams::default().arm.mu[2];
        p.chain.damping = [0.1, 0.3, 0.0, 0.1, 0.0, 0.1];
        assert_eq!(p.validate().unwrap_err().name, "damping");
        p.chain.damping = [0.0; 6];
        p.chain.link3_mass = 0.0;
        assert_eq!(p.validate().unwrap_err().name, "link3_mass");
    }

    #[test]
    fn a_chain_whose_joint_moves_no_inertia_is_refused_by_name() {
        // Link 3 a point mass on joint 3's axis: M33 = 0 without rotors.
        let mut p = PlantParams {
            structure: Structure::Chain,
            ..PlantParams::default()
        };
        p.chain.link3_com = [0.0; 3];
        p.chain.link3_inertia = [0.0; 6];
        p.chain.tip_xyz = [0.0; 3];
        let e = Plant::new(p, Actuation::Torques).unwrap_err();
        assert_eq!(e.name, "link3_inertia");
        assert!(e.to_string().contains("moves no inertia"), "{e}");
        // The rotor's inertia makes it move something: accepted in motor mode.
        Plant::new(p, Actuation::Motors).unwrap();
    }

    #[test]
    fn energy_decays_with_dissipation() {
        let p = PlantParams::default();
        for actuation in [Actuation::Torques, Actuation::Motors] {
            let plant = Plant::new(p, actuation).unwrap();
            let mut x = initial_state(
                &Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_6),
                &Vector3::zeros(),
            );
            let mut e = plant.energy(&x);
            for _ in 0..50 {
                swing(&plant, &mut x, 0.02);
                let e_new = plant.energy(&x);
                assert!(e_new <= e + 1e-12, "energy rose from {e} to {e_new}");
                e = e_new;
            }
        }
    }

    #[test]
    fn motor_power_balance() {
        // d/dt (T + V + ½ L i²) = Σ V_k i_k − R_a i² − θ̇ᵀ D θ̇ − (gear losses none): with μ = b_v = 0
        // and a constant voltage, electrical energy in equals stored plus Joule heat.
        let mut p = PlantParams::default();
        p.arm.mu = [0.0; 3];
        for m in p.motors.iter_mut() {
            m.b_v = 0.0;
        }
        let plant = Plant::new(p, Actuation::Motors).unwrap();
        let v = Vector3::new(3.0, -2.0, 1.5);
        let mut x = initial_state(&Vector3::new(0.3, 0.2, 0.1), &Vector3::zeros());
        let x0 = x;
        // Augment with the integrals of the power in and the Joule loss.
        let f = |_t: f64, z: &SVector<f64, 11>| {
            let xs = PlantState::from_fn(|i, _| z[i]);
            let dx = plant.derivative(&xs, &v);
            let i = current(&xs);
            let mut dz = SVector::<f64, 11>::zeros();
            dz.fixed_rows_mut::<9>(0).copy_from(&dx);
            dz[9] = v.dot(&i);
            dz[10] = p.motors[0].r_a * i.norm_squared();
            dz
        };
        let mut z = SVector::<f64, 11>::zeros();
        z.fixed_rows_mut::<9>(0).copy_from(&x);
        Dopri5::default()
            .integrate(f, 0.0, &mut z, 0.5, &TIGHT)
            .unwrap();
        x.copy_from(&z.fixed_rows::<9>(0));
        let magnetic = |x: &PlantState| 0.5 * p.motors[0].l_a * current(x).norm_squared();
        let stored = plant.energy(&x) + magnetic(&x) - plant.energy(&x0) - magnetic(&x0);
        let balance = z[9] - z[10] - stored;
        assert!(
            balance.abs() < 1e-9 * z[9].abs().max(1.0),
            "power balance off by {balance}"
        );
    }

    #[test]
    fn motor_power_balance_with_the_split_integrator() {
        // As motor_power_balance, through the plant's default integrator (docs/model.md §15) over
        // 1 ms held voltages, one of them saturated: the energy integrals by 3-point Gauss–Legendre
        // quadrature on 0.25 ms panels, the state carried from node to node (calls of 0.05–0.2 ms).
        use crate::armature::PlantIntegrator;
        let mut p = PlantParams::default();
        p.arm.mu = [0.0; 3];
        for m in p.motors.iter_mut() {
            m.b_v = 0.0;
        }
        let plant = Plant::new(p, Actuation::Motors).unwrap();
        let mut x = initial_state(&Vector3::new(0.3, 0.2, 0.1), &Vector3::zeros());
        let x0 = x;
        let mut integrator = PlantIntegrator::split();
        let (mut power_in, mut joule) = (0.0, 0.0);
        let nodes = [0.5 - 0.15f64.sqrt(), 0.5, 0.5 + 0.15f64.sqrt()];
        let weights = [5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0];
        let panel = 0.25e-3;
        for n in 0..300 {
            let s = n as f64 * 1e-3;
            let command = Vector3::new(3.0 + 20.0 * (5.0 * s).sin(), -2.0, 1.5 * (9.0 * s).cos());
            let v = plant.applied_voltage(&command);
            for k in 0..4 {
                let start = s + k as f64 * panel;
                let mut t = start;
                for (node, w) in nodes.iter().zip(weights) {
                    let t_node = start + node * panel;
                    integrator
                        .integrate(&plant, &command, t, &mut x, t_node, &TIGHT, &mut None)
                        .unwrap();
                    t = t_node;
                    let i = current(&x);
                    power_in += w * panel * v.dot(&i);
                    joule += w * panel * p.motors[0].r_a * i.norm_squared();
                }
                integrator
                    .integrate(
                        &plant,
                        &command,
                        t,
                        &mut x,
                        start + panel,
                        &TIGHT,
                        &mut None,
                    )
                    .unwrap();
            }
        }
        let magnetic = |x: &PlantState| 0.5 * p.motors[0].l_a * current(x).norm_squared();
        let stored = plant.energy(&x) + magnetic(&x) - plant.energy(&x0) - magnetic(&x0);
        let balance = power_in - joule - stored;
        assert!(
            balance.abs() < 1e-9 * power_in.abs().max(1.0),
            "power balance off by {balance} (power in {power_in})"
        );
    }
}
