//! ArmPlant: the three-joint arm on three DC gearmotors (docs/model.md §1–5) as an FMI 2.0
//! Co-Simulation FMU. The physics lives in `arm-model`; the FMI layer in `fmi-layer`; this
//! file is the model: how parameters become a plant, how a step is integrated, and what the
//! outputs are.

pub mod variables;

use arm_model::armature::PlantIntegrator;
use arm_model::noise::GaussianNoise;
use arm_model::ode::Tolerance;
use arm_model::params::{PlantParams, Structure};
use arm_model::plant::{self, Actuation, KnownRate, Plant, PlantState};
use arm_model::uncertainty::{Uncertainty, UncertaintyMode};
use arm_model::Vector3;
use fmi_layer::{Experiment, Model, ModelInfo, StepFailure, Values};
use serde::{Deserialize, Serialize};
use variables::*;

/// Internal integrator steps allowed per communication step before fmi2DoStep gives up with
/// fmi2Discard (a 1 ms step needs a few; a 100 s step at 1e-9 about 10⁵).
const MAX_STEPS_PER_CALL: u64 = 2_000_000;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ArmPlant {
    nominal: PlantParams,
    plant: Plant,
    uncertainty: Option<Uncertainty>,
    x: PlantState,
    integrator: PlantIntegrator,
    tolerance: Tolerance,
    noise: GaussianNoise,
    noise_std: [f64; 2],
    /// The noise of the current sample, drawn once per communication point.
    noise_sample: [f64; 6],
    /// ẋ at `x` from the last step, for the outputs and the next step (not stored in an FMU
    /// state: it is recomputed, with the same result).
    #[serde(skip)]
    known_rate: Option<KnownRate>,
}

impl ArmPlant {
    fn input(&self, v: &Values) -> Vector3<f64> {
        Vector3::from(match self.plant.actuation() {
            Actuation::Motors => v.array::<3>(V),
            Actuation::Torques => v.array::<3>(TAU),
        })
    }

    fn draw_noise(&mut self) {
        let (q, qd) = self.noise_sample.split_at_mut(3);
        self.noise.sample_into(self.noise_std[0], q);
        self.noise.sample_into(self.noise_std[1], qd);
    }

    fn write_outputs(&self, v: &mut Values) {
        let x = &self.x;
        let u = self.input(v);
        let (q, qd) = (plant::theta(x), plant::omega(x));
        v.set_array(Q, q.into());
        v.set_array(QD, qd.into());
        let n = &self.noise_sample;
        v.set_array(Q_MEAS, [q[0] + n[0], q[1] + n[1], q[2] + n[2]]);
        v.set_array(QD_MEAS, [qd[0] + n[3], qd[1] + n[4], qd[2] + n[5]]);
        v.set_array(CURRENT, plant::current(x).into());
        v.set_array(TAU_MOTOR, self.plant.joint_torque(x, &u).into());
        v.set_array(V_APPLIED, self.plant.applied_voltage(&u).into());
        let tip = self.plant.tip(x);
        v.set_real(TIP_X, tip.x);
        v.set_real(TIP_Y, tip.y);
        v.set_real(TIP_Z, tip.z);
        v.set_real(TIP_PHI, tip.phi);
        v.set_real(ENERGY, self.plant.energy(x));
        let dx = self
            .known_rate
            .and_then(|k| k.derivative(&self.plant, x, &u))
            .unwrap_or_else(|| self.plant.derivative(x, &u));
        v.set_array(QDD, plant::omega(&dx).into());
        v.set_array(DI, plant::current(&dx).into());
        self.write_parameters_in_use(v);
    }

    fn write_parameters_in_use(&self, v: &mut Values) {
        let p = self.plant.params();
        let (m, l, cm, inertia) = match p.structure {
            Structure::Planar => (p.arm.m, p.arm.l, p.arm.cm, p.arm.inertia),
            Structure::Chain => {
                let figures = std::array::from_fn::<_, 3, _>(|k| p.chain.planar_figures(k));
                let figure = |i: usize| figures.map(|f| f[i]);
                (figure(0), figure(1), figure(2), figure(3))
            }
        };
        v.set_array(M_ACTUAL, m);
        v.set_array(L_ACTUAL, l);
        v.set_array(CM_ACTUAL, cm);
        v.set_array(I_ACTUAL, inertia);
        let motor = |f: fn(&arm_model::params::MotorParams) -> f64| p.motors.each_ref().map(f);
        v.set_array(B_V_ACTUAL, motor(|m| m.b_v));
        v.set_array(J_M_ACTUAL, motor(|m| m.j_m));
        v.set_array(K_M_ACTUAL, motor(|m| m.k_m));
        v.set_array(K_G_ACTUAL, motor(|m| m.k_g));
        v.set_array(R_A_ACTUAL, motor(|m| m.r_a));
        v.set_array(L_A_ACTUAL, motor(|m| m.l_a));
    }
}

/// The model identifier (and name): the shared object's and the GUID's.
const IDENTIFIER: &str = "ArmPlant";

/// The version of the FMU state's layout: raise it whenever a field of the model (and so of a
/// serialized state) is added, removed or retyped; the GUID changes with it.
const STATE_VERSION: u32 = 7;

impl Model for ArmPlant {
    const INFO: ModelInfo = arm_interface::model_info!(
        IDENTIFIER,
        TABLE,
        STATE_VERSION,
        "Three-joint planar robot arm on three Pittman GM9413-3 DC gearmotors (Lagrangian rigid-body model, docs/model.md 1-5)",
        include_str!("documentation.html")
    );

    fn initialize(v: &mut Values, experiment: &Experiment) -> Result<Self, String> {
        let nominal = arm_interface::plant_params(v, &PHYSICAL);
        nominal.validate().map_err(|e| e.to_string())?;
        let actuation = match v.integer(ACTUATOR_MODE) {
            0 => Actuation::Motors,
            _ => Actuation::Torques,
        };
        let fraction = v.real(UNCERTAINTY);
        let mut uncertainty = (fraction > 0.0).then(|| {
            let mode = match v.integer(UNCERTAINTY_MODE) {
                0 => UncertaintyMode::OncePerRun,
                _ => UncertaintyMode::EveryStep,
            };
            Uncertainty::new(fraction, mode, v.integer(UNCERTAINTY_SEED) as u32 as u64)
        });
        let params = match uncertainty.as_mut() {
            Some(u) => u.next_params(&nominal),
            None => nominal,
        };
        let plant = Plant::new(params, actuation)
            .map_err(|e| format!("{e} (after the parametric uncertainty was applied)"))?
            .with_load(Vector3::from(v.array(TAU_LOAD)));
        let rel = experiment.tolerance.unwrap_or(v.real(REL_TOL));
        let mut model = ArmPlant {
            nominal,
            plant,
            uncertainty,
            x: plant::initial_state(&Vector3::from(v.array(Q0)), &Vector3::from(v.array(QD0))),
            integrator: match v.integer(INTEGRATOR) {
                0 => PlantIntegrator::split(),
                _ => PlantIntegrator::dormand_prince(),
            },
            tolerance: Tolerance {
                rel,
                abs: rel,
                max_steps: MAX_STEPS_PER_CALL,
            },
            noise: GaussianNoise::new(v.integer(NOISE_SEED) as u32 as u64),
            noise_std: [v.real(NOISE_Q_STD), v.real(NOISE_QD_STD)],
            noise_sample: [0.0; 6],
            known_rate: None,
        };
        model.draw_noise();
        model.write_outputs(v);
        Ok(model)
    }

    fn update_outputs(&mut self, v: &mut Values) {
        self.write_outputs(v);
    }

    /// Model Exchange: x = [θ1..3, θ̇1..3, i1..3], the order of qd, qdd, di in the table. In
    /// Model Exchange the importer's solver integrates; the uncertainty is the first draw (the
    /// per-step mode has no communication steps to redraw at) and the noise sample is held.
    const CONTINUOUS_STATES: usize = plant::STATE_LEN;

    /// No event indicators: the voltage saturation acts on the inputs, which change only at the
    /// importer's event or communication instants, so it causes no state event.
    const EVENT_INDICATORS: usize = 0;

    fn continuous_states(&self, x: &mut [f64]) {
        x.copy_from_slice(self.x.as_slice());
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }

    fn derivatives(&self, v: &Values, dx: &mut [f64]) {
        dx.copy_from_slice(self.plant.derivative(&self.x, &self.input(v)).as_slice());
    }

    /// do_step reads V or τ from the values itself.
    const STEP_NEEDS_FRESH_OUTPUTS: bool = false;

    fn do_step(&mut self, v: &mut Values, t: f64, h: f64) -> Result<(), StepFailure> {
        if let Some(u) = self.uncertainty.as_mut() {
            if u.mode() == UncertaintyMode::EveryStep {
                let params = u.next_params(&self.nominal);
                self.plant = Plant::new(params, self.plant.actuation())
                    .map_err(|e| StepFailure::Error(format!("uncertainty draw: {e}")))?
                    .with_load(*self.plant.load());
            }
        }
        let u = self.input(v);
        let result = self.integrator.integrate(
            &self.plant,
            &u,
            t,
            &mut self.x,
            t + h,
            &self.tolerance,
            &mut self.known_rate,
        );
        if let Err(e) = result {
            let reached = e.reached();
            self.write_outputs(v);
            return Err(StepFailure::Discard {
                reached,
                message: format!("{e}; the state is valid at t = {reached}"),
            });
        }
        // The outputs at t + h are written by update_outputs on the next read.
        self.draw_noise();
        Ok(())
    }
}

fmi_layer::export_fmi2!(ArmPlant);
fmi_layer::export_fmi3!(ArmPlant);

fmi_layer::pin_interface!(ArmPlant);
