//! SdreController: the SDRE tracking controller with the SDRE observer and the quintic
//! reference (docs/model.md §6–13) as an FMI 2.0 Co-Simulation FMU. The loop is
//! `sdre_control::regulator::Regulator` (its module documentation describes a point and a
//! step), the nominal model `arm-model`'s (the plant's own code), the FMI layer `fmi-layer`;
//! this file maps the variables to and from the regulator.
//!
//! At each communication point t_k (docs/interface.md, Coupling) the master sets the measurements
//! y_k and reads the command; `fmi2DoStep(t_k, h)` advances the regulator to t_k + h with the
//! command held. Reading the outputs twice at one point, or setting the inputs again,
//! recomputes from the state at the start of the point.

pub mod variables;

use arm_model::chain::ChainModel;
use arm_model::kinematics::inverse_kinematics;
use arm_model::params::{PlantParams, Structure};
use arm_model::Vector3;
use fmi_layer::{Experiment, Model, ModelInfo, StepFailure, Values};
use sdre_control::controller::Design;
use sdre_control::gain_policy::GainMeasure;
use sdre_control::regulator::{Config, Measurement, ReferenceSource, Regulator};
use sdre_control::trajectory::{Boundary, Quintic, Reference};
use serde::{Deserialize, Serialize};
use variables::*;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SdreControllerFmu {
    regulator: Regulator,
}

fn vec3(v: &Values, var: fmi_layer::Var) -> Vector3<f64> {
    Vector3::from(v.array::<3>(var))
}

fn joint_goal(v: &Values, plant: &PlantParams) -> Result<Vector3<f64>, String> {
    if v.integer(TARGET_SPACE) == 0 {
        return Ok(vec3(v, Q_GOAL));
    }
    let elbow = v.integer(ELBOW);
    if elbow == 0 {
        return Err("elbow = 0: choose +1 or -1".into());
    }
    // Each goal parameter belongs to one structure's goal (one way to set each quantity).
    let other = match plant.structure {
        Structure::Chain => TIP_GOAL_PHI,
        Structure::Planar => TIP_GOAL_Z,
    };
    let (unused, value) = (&TABLE[other.index], v.real(other));
    if Some(value) != unused.start_value(0) {
        return Err(format!(
            "{} = {value} is set, but the goal of structure = {} does not use it: leave it at its default",
            unused.name, plant.structure as u8
        ));
    }
    if plant.structure == Structure::Chain {
        return chain_goal(v, plant, elbow as f64);
    }
    inverse_kinematics(
        &plant.arm,
        v.real(TIP_GOAL_X),
        v.real(TIP_GOAL_Y),
        v.real(TIP_GOAL_PHI),
        elbow as f64,
    )
    .map_err(|e| {
        format!(
            "Cartesian goal (tip_goal_x, tip_goal_y, tip_goal_phi) = ({}, {}, {}): {e}",
            v.real(TIP_GOAL_X),
            v.real(TIP_GOAL_Y),
            v.real(TIP_GOAL_PHI)
        )
    })
}

/// A chain's Cartesian goal: the tip point `tip_xyz` at (tip_goal_x, tip_goal_y, tip_goal_z),
/// by the chain's numerical inverse kinematics (docs/model.md 2.1), the branch `elbow` (the sign
/// of theta3) nearest q_start.
fn chain_goal(v: &Values, plant: &PlantParams, elbow: f64) -> Result<Vector3<f64>, String> {
    let chain = ChainModel::new(&plant.chain.chain()).map_err(|e| e.to_string())?;
    if chain.is_planar() {
        return Err("target_space = 1 with a planar chain (every joint axis parallel): its tip moves in a plane, so a goal point in space over- or under-determines it; give the goal in joints (target_space = 0, q_goal)".into());
    }
    let goal = Vector3::new(v.real(TIP_GOAL_X), v.real(TIP_GOAL_Y), v.real(TIP_GOAL_Z));
    chain
        .inverse_kinematics(&plant.chain.tip_xyz.into(), &goal, elbow, &vec3(v, Q_START))
        .map_err(|e| {
            format!(
                "Cartesian goal (tip_goal_x, tip_goal_y, tip_goal_z) = ({}, {}, {}): {e}",
                goal[0], goal[1], goal[2]
            )
        })
}

fn reference_source(v: &Values, plant: &PlantParams) -> Result<ReferenceSource, String> {
    if v.integer(REFERENCE_MODE) == 1 {
        return Ok(ReferenceSource::External);
    }
    let (t0, tf) = (v.real(T_START), v.real(T_FINAL));
    if tf <= t0 {
        return Err(format!("t_final = {tf} must be after t_start = {t0}"));
    }
    let goal = joint_goal(v, plant)?;
    let (q0, qd0, qdd0) = (vec3(v, Q_START), vec3(v, QD_START), vec3(v, QDD_START));
    let (qdf, qddf) = (vec3(v, QD_GOAL), vec3(v, QDD_GOAL));
    let start = std::array::from_fn(|k| Boundary {
        q: q0[k],
        qd: qd0[k],
        qdd: qdd0[k],
    });
    let end = std::array::from_fn(|k| Boundary {
        q: goal[k],
        qd: qdf[k],
        qdd: qddf[k],
    });
    Ok(ReferenceSource::Quintic(Quintic::new(t0, tf, start, end)))
}

/// The regulator's configuration from the variables (the table holds the defaults).
pub fn config(v: &Values) -> Result<Config, String> {
    let plant = arm_interface::plant_params(v, &PHYSICAL);
    let design = match v.integer(DESIGN) {
        0 => Design::Sampled,
        1 => Design::Continuous,
        other => {
            return Err(format!(
                "design = {other}: choose 0 (sampled) or 1 (continuous)"
            ))
        }
    };
    Ok(Config {
        plant,
        drive_motors: v.integer(OUTPUT_MODE) == 0,
        q_weight: v.array(Q_WEIGHT),
        r_weight: v.array(R_WEIGHT),
        design,
        sample_time: v.real(SAMPLE_TIME),
        use_observer: v.boolean(USE_OBSERVER),
        measured: v.booleans(MEASURED).try_into().expect("6 flags"),
        q_obs: v.array(Q_OBS),
        r_obs: v.array(R_OBS),
        x_hat0: v.array(X_HAT0),
        reference: reference_source(v, &plant)?,
        limit_current: v.boolean(LIMIT_CURRENT),
        current_measured: v.boolean(CURRENT_MEASURED),
        estimate_disturbance: v.boolean(ESTIMATE_DISTURBANCE),
        t_dist: v.array(T_DIST),
        command_delay: v.integer(COMMAND_DELAY) == 1,
        gain_update_every: v.integer(GAIN_UPDATE_EVERY).max(1) as u64,
        gain_tolerance: v.real(GAIN_TOLERANCE),
        gain_measure: GainMeasure::default(),
    })
}

impl SdreControllerFmu {
    fn write_outputs(&mut self, v: &mut Values) {
        let measurement = Measurement {
            q: vec3(v, Q_MEAS),
            qd: vec3(v, QD_MEAS),
            current: vec3(v, I_MEAS),
            reference: Reference {
                q: vec3(v, Q_REF_IN),
                qd: vec3(v, QD_REF_IN),
                qdd: vec3(v, QDD_REF_IN),
            },
        };
        let c = self.regulator.command(&measurement);
        v.set_array(D_HAT, c.d_hat.into());
        write_command(v, &c.tau, &c.volts);
        v.set_array(Q_HAT, c.q_hat.into());
        v.set_array(QD_HAT, c.qd_hat.into());
        v.set_array(Q_REF, c.reference.q.into());
        v.set_array(QD_REF, c.reference.qd.into());
        v.set_array(QDD_REF, c.reference.qdd.into());
        v.set_real(RICCATI_RESIDUAL, c.riccati_residual);
        v.integer[GAIN_FALLBACKS.slot] = c.gain_fallbacks as i32;
        v.integer[GAIN_UPDATES.slot] = c.gain_updates as i32;
        v.set_boolean(CONTROLLABLE, c.controllable);
        v.set_boolean(OBSERVABLE, c.observable);
    }
}

/// The command's outputs: the torque and, in motor mode, the voltage (zero in torque mode).
fn write_command(v: &mut Values, tau: &Vector3<f64>, volts: &Vector3<f64>) {
    v.set_array(TAU, (*tau).into());
    v.set_array(V, (*volts).into());
}

/// The model identifier (and name): the shared object's and the GUID's.
const IDENTIFIER: &str = "SdreController";

/// The version of the FMU state's layout: raise it whenever a field of the model (and so of a
/// serialized state) is added, removed or retyped; the GUID changes with it.
const STATE_VERSION: u32 = 12;

impl Model for SdreControllerFmu {
    const INFO: ModelInfo = arm_interface::model_info!(
        IDENTIFIER,
        TABLE,
        STATE_VERSION,
        "SDRE tracking controller with SDRE state observer and quintic reference for the three-joint arm (docs/model.md 6-8)",
        include_str!("documentation.html")
    );

    /// The FMI 3.0 edition's sample clock ticks every sample_time (docs/interface.md, FMI 3.0).
    const SAMPLE_PERIOD: Option<fmi_layer::Var> = Some(SAMPLE_TIME);

    fn initialize(v: &mut Values, experiment: &Experiment) -> Result<Self, String> {
        let regulator = Regulator::new(&config(v)?, experiment.start_time)?;
        let mut model = SdreControllerFmu { regulator };
        model.write_outputs(v);
        Ok(model)
    }

    fn update_outputs(&mut self, v: &mut Values) {
        self.write_outputs(v);
    }

    fn do_step(&mut self, v: &mut Values, t: f64, h: f64) -> Result<(), StepFailure> {
        self.regulator.advance(t, h).map_err(StepFailure::Error)?;
        // With command_delay the next point's command is made now, and shown at once.
        if let Some((tau, volts)) = self.regulator.pending_command() {
            write_command(v, &tau, &volts);
        }
        Ok(())
    }

    /// With command_delay the command does not depend on the point's measurements (docs/model.md
    /// §13): a Jacobi master's read of it before it sets them needs no update.
    fn output_is_current(&self, var: fmi_layer::Var) -> bool {
        (var == V || var == TAU) && self.regulator.pending_command().is_some()
    }

    fn take_event(&mut self) -> Option<String> {
        self.regulator.take_notice()
    }
}

fmi_layer::export_fmi2!(SdreControllerFmu);
fmi_layer::export_fmi3!(SdreControllerFmu);

fmi_layer::pin_interface!(SdreControllerFmu);
