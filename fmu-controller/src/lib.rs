//! SdreController: the SDRE tracking controller with the SDRE observer and the quintic
//! reference (MODEL.md §6–8) as an FMI 2.0 Co-Simulation FMU. The control laws live in
//! `sdre-control`, the nominal model in `arm-model` (the plant's own code), the FMI layer in
//! `fmi2-export`; this file wires parameters, inputs and outputs to them.
//!
//! At each communication point t_k (INTERFACE.md, Coupling) the master sets the measurements
//! y_k and reads the command, computed from y_k (or from the estimate x̂(t_k)) and the reference
//! at t_k; `fmi2DoStep(t_k, h)` then advances the observer and the reference to t_k + h with the
//! command held. The gains are updated every `gain_update_every` steps. Reading the outputs
//! twice at one point, or setting the inputs again, recomputes from the state at the start of
//! the point, so counters are not counted twice.

pub mod variables;

use arm_model::arm::ArmDynamics;
use arm_model::kinematics::inverse_kinematics;
use arm_model::params::{check, MotorParams, Rule};
use arm_model::Vector3;
use fmi2_export::{Experiment, Model, ModelInfo, StepFailure, Values};
use sdre_control::controller::{voltage, GainState, SdreController};
use sdre_control::observer::{Drive, Estimate, ObserverGain, SdreObserver};
use sdre_control::sdc::{split, thesis_state, Vector6};
use sdre_control::trajectory::{Boundary, Quintic, Reference};
use serde::{Deserialize, Serialize};
use variables::*;

/// Gains and diagnostics of the controller and the observer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Gains {
    controller: GainState,
    observer: ObserverGain,
}

impl Gains {
    /// `*self = *source` at a fraction of the cost: it runs at every point after an update,
    /// and the 3.8 kB factorizations inside the histories change only when they are refreshed.
    fn assign_from(&mut self, source: &Gains) {
        let Gains {
            controller,
            observer,
        } = source;
        self.controller.assign_from(controller);
        self.observer.assign_from(observer);
    }
}

/// Where the reference comes from. (Held by value; the enum's size does not matter here.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
enum ReferenceSource {
    Quintic(Quintic),
    External,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SdreControllerFmu {
    controller: SdreController,
    /// The motors when driving voltages.
    motors: Option<[MotorParams; 3]>,
    observer: Option<SdreObserver>,
    estimate: Estimate,
    reference: ReferenceSource,
    gain_update_every: u64,
    /// Communication steps completed.
    steps: u64,
    time: f64,
    /// Gains at the start of the current communication point, and the working copy its update
    /// is made in. Boxed, so that committing an update at the step swaps two pointers.
    committed: Box<Gains>,
    current: Box<Gains>,
    /// Whether `current` equals `committed` (no update made in it since they were last
    /// synchronised). Not stored: a restored state synchronises once more.
    #[serde(skip)]
    in_sync: bool,
    /// The command and measurement of the current point (held over the step).
    tau: Vector3<f64>,
    volts: Vector3<f64>,
    y: Vector6,
}

fn vec3(v: &Values, var: fmi2_export::Var) -> Vector3<f64> {
    Vector3::from(v.array::<3>(var))
}

fn joint_goal(v: &Values, arm: &arm_model::params::ArmParams) -> Result<Vector3<f64>, String> {
    if v.integer(TARGET_SPACE) == 0 {
        return Ok(vec3(v, Q_GOAL));
    }
    let elbow = v.integer(ELBOW);
    if elbow == 0 {
        return Err("elbow = 0: choose +1 or -1".into());
    }
    inverse_kinematics(
        arm,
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

fn reference_source(
    v: &Values,
    arm: &arm_model::params::ArmParams,
) -> Result<ReferenceSource, String> {
    if v.integer(REFERENCE_MODE) == 1 {
        return Ok(ReferenceSource::External);
    }
    let (t0, tf) = (v.real(T_START), v.real(T_FINAL));
    if tf <= t0 {
        return Err(format!("t_final = {tf} must be after t_start = {t0}"));
    }
    let goal = joint_goal(v, arm)?;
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

fn check_weights(v: &Values, measured: &[bool; 6]) -> Result<(), String> {
    for (k, r) in v.reals(R_WEIGHT).iter().enumerate() {
        check(&format!("R[{}]", k + 1), *r, Rule::Positive).map_err(|e| e.to_string())?;
    }
    for (k, r) in v.reals(R_OBS).iter().enumerate() {
        if measured[k] {
            check(&format!("R_obs[{}]", k + 1), *r, Rule::Positive).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

impl SdreControllerFmu {
    fn uses_observer(&self) -> bool {
        self.observer.is_some()
    }

    /// The state the control law uses: the estimate, or the measurements.
    fn state(&self) -> Vector6 {
        if self.uses_observer() {
            self.estimate.x_hat
        } else {
            self.y
        }
    }

    fn reference(&self, v: &Values) -> Reference {
        match &self.reference {
            ReferenceSource::Quintic(q) => q.at(self.time),
            ReferenceSource::External => Reference {
                q: vec3(v, Q_REF_IN),
                qd: vec3(v, QD_REF_IN),
                qdd: vec3(v, QDD_REF_IN),
            },
        }
    }

    fn write_outputs(&mut self, v: &mut Values) {
        self.y = thesis_state(&vec3(v, Q_MEAS), &vec3(v, QD_MEAS));
        let x = self.state();
        if !self.in_sync {
            self.current.assign_from(&self.committed);
            self.in_sync = true;
        }
        if self.steps.is_multiple_of(self.gain_update_every) {
            self.in_sync = false;
            // Failures are counted in the gain states; the previous gain stays in use.
            let _ = self
                .controller
                .update_gain(&x, &mut self.current.controller);
            if let Some(obs) = &self.observer {
                let _ = obs.update_gain(&self.estimate.x_hat, &mut self.current.observer);
            }
        }
        let r = self.reference(v);
        self.tau = self
            .controller
            .torque(&x, &r, self.current.controller.gain.as_ref());
        let (q, qd) = split(&x);
        self.volts = match &self.motors {
            Some(m) => voltage(m, &self.tau, &qd),
            None => Vector3::zeros(),
        };
        v.set_array(V, self.volts.into());
        v.set_array(TAU, self.tau.into());
        v.set_array(Q_HAT, q.into());
        v.set_array(QD_HAT, qd.into());
        v.set_array(Q_REF, r.q.into());
        v.set_array(QD_REF, r.qd.into());
        v.set_array(QDD_REF, r.qdd.into());
        let g = &self.current;
        v.set_real(RICCATI_RESIDUAL, g.controller.residual);
        v.integer[GAIN_FALLBACKS.slot] = (g.controller.fallbacks + g.observer.fallbacks) as i32;
        v.set_boolean(CONTROLLABLE, g.controller.controllable);
        v.set_boolean(OBSERVABLE, !self.uses_observer() || g.observer.observable);
    }
}

impl Model for SdreControllerFmu {
    const INFO: ModelInfo = ModelInfo {
        model_name: "SdreController",
        model_identifier: "SdreController",
        // Change this whenever the variable table or the layout of the FMU state changes (a
        // serialized state names the GUID it was made by; another GUID is refused).
        guid: "{9d3f6a20-7c41-4e5b-8f02-5dcb1e7a0002}",
        description: "SDRE tracking controller with SDRE state observer and quintic reference for the three-joint arm (MODEL.md 6-8)",
        version: env!("CARGO_PKG_VERSION"),
        author: arm_interface::AUTHOR,
        default_experiment: arm_interface::DEFAULT_EXPERIMENT,
        documentation: include_str!("documentation.html"),
        variables: TABLE,
    };

    fn initialize(v: &mut Values, experiment: &Experiment) -> Result<Self, String> {
        let params = arm_interface::plant_params(v, &PHYSICAL);
        params.validate().map_err(|e| e.to_string())?;
        let measured: [bool; 6] = v.booleans(MEASURED).try_into().expect("6 flags");
        check_weights(v, &measured)?;
        let motors = (v.integer(OUTPUT_MODE) == 0).then_some(params.motors);
        let dynamics = match &motors {
            Some(m) => ArmDynamics::with_motors(&params.arm, m),
            None => ArmDynamics::bare(&params.arm),
        };
        let q_diag: [f64; 6] = v.array(Q_WEIGHT);
        let controller = SdreController::new(dynamics, q_diag, v.array(R_WEIGHT));
        let x_hat0 = Vector6::from(v.array::<6>(X_HAT0));
        let observer = if v.boolean(USE_OBSERVER) {
            if !measured.contains(&true) {
                return Err(
                    "measured[1..6] are all false: the observer needs at least one measured state"
                        .into(),
                );
            }
            let drive = motors.map_or(Drive::Torques, Drive::Motors);
            let obs = SdreObserver::new(dynamics, drive, measured, v.array(Q_OBS), v.array(R_OBS));
            if !obs.observable_at(&x_hat0) {
                return Err(format!(
                    "the measured states {measured:?} leave the state unobservable at x_hat0: measure at least one angle"
                ));
            }
            Some(obs)
        } else {
            if let Some(k) = measured.iter().position(|m| !m) {
                return Err(format!(
                    "use_observer = false needs all six states measured, but measured[{}] is false",
                    k + 1
                ));
            }
            None
        };
        let mut model = SdreControllerFmu {
            controller,
            motors,
            observer,
            estimate: Estimate::new(x_hat0),
            reference: reference_source(v, &params.arm)?,
            gain_update_every: v.integer(GAIN_UPDATE_EVERY).max(1) as u64,
            steps: 0,
            time: experiment.start_time,
            committed: Box::default(),
            current: Box::default(),
            in_sync: true,
            tau: Vector3::zeros(),
            volts: Vector3::zeros(),
            y: Vector6::zeros(),
        };
        model.write_outputs(v);
        Ok(model)
    }

    fn update_outputs(&mut self, v: &mut Values) {
        self.write_outputs(v);
    }

    fn do_step(&mut self, _v: &mut Values, t: f64, h: f64) -> Result<(), StepFailure> {
        if let Some(obs) = &self.observer {
            let u = if self.motors.is_some() {
                self.volts
            } else {
                self.tau
            };
            let gain = self.current.observer.gain;
            obs.advance(&mut self.estimate, &u, &self.y, gain.as_ref(), t, h)
                .map_err(|e| StepFailure::Error(format!("observer: {e}")))?;
        }
        if !self.in_sync {
            // The updated gains become the committed ones; the old ones are brought up to date
            // at the next point.
            std::mem::swap(&mut self.committed, &mut self.current);
        }
        self.steps += 1;
        self.time = t + h;
        Ok(())
    }
}

fmi2_export::export_fmi2!(SdreControllerFmu);

fmi2_export::pin_interface!(
    SdreControllerFmu,
    "{9d3f6a20-7c41-4e5b-8f02-5dcb1e7a0002}",
    16059175144332899333
);
