//! SdreController: the SDRE tracking controller with the SDRE observer and the quintic
//! reference (docs/model.md §6–8) as an FMI 2.0 Co-Simulation FMU. The control laws live in
//! `sdre-control`, the nominal model in `arm-model` (the plant's own code), the FMI layer in
//! `fmi-layer`; this file wires parameters, inputs and outputs to them.
//!
//! At each communication point t_k (docs/interface.md, Coupling) the master sets the measurements
//! y_k and reads the command, computed from y_k (or from the estimate x̂(t_k)) and the reference
//! at t_k; `fmi2DoStep(t_k, h)` then advances the observer and the reference to t_k + h with the
//! command held. The gains are updated every `gain_update_every` steps. Reading the outputs
//! twice at one point, or setting the inputs again, recomputes from the state at the start of
//! the point, so counters are not counted twice.
//!
//! `design` chooses the thesis's continuous-time design or (the default) the sampled-data design
//! for the step h in use (docs/model.md §10): h is the `communicationStepSize` of the last
//! fmi2DoStep, `sample_time` before the first. With the observer, the sampled design corrects
//! the prediction with y_k at the point, so the command of t_k uses y_k, and predicts over
//! the step with the command held.
//!
//! With `command_delay` = 1 (docs/model.md §13) the command read at t_k is the one made at the
//! step into t_k, from y_{k−1} and the state predicted for t_k with the command already sent:
//! it no longer depends on the inputs of the point (but at the first), so a Jacobi master,
//! which hands the plant the command read before the point's measurements were set, and a
//! master in docs/interface.md's order drive the same loop.

pub mod variables;

use arm_model::arm::ArmDynamics;
use arm_model::kinematics::inverse_kinematics;
use arm_model::params::{check, MotorParams, Rule};
use arm_model::Vector3;
use fmi_layer::{Experiment, Model, ModelInfo, StepFailure, Values};
use sdre_control::controller::{voltage, Design, GainState, SdreController};
use sdre_control::current_limit::CurrentLimit;
use sdre_control::disturbance::DisturbanceEstimate;
use sdre_control::observer::{Drive, Estimate, NominalModel, ObserverGain, SdreObserver};
use sdre_control::sdc::{split, thesis_state, Gain, Vector6};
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
    /// The observer's estimate at the start of the point: x̂(t_k) in the continuous design, the
    /// prediction x̂⁻_k in the sampled one.
    estimate: Estimate,
    /// The state the command of the current point uses: the measurement, the estimate, or the
    /// sampled design's corrected estimate x̂_k.
    x_point: Vector6,
    reference: ReferenceSource,
    /// The step the sampled design designs for: `sample_time`, then the last step's.
    step: f64,
    sample_time: f64,
    /// The disturbance estimate (`estimate_disturbance`) at the start of the point and after the
    /// point's correction (committed at the step).
    disturbance: Option<DisturbanceEstimate>,
    disturbance_now: Option<DisturbanceEstimate>,
    /// The measured angles of the last point, and which angles are measured.
    last_angles: Option<Vector3<f64>>,
    angles_measured: [bool; 3],
    /// Without the observer: the model the disturbance estimate predicts the measurements with,
    /// and the prediction of this point's from the last.
    predictor: NominalModel,
    prediction: Option<Estimate>,
    /// The current limit (motor mode, `limit_current`): its state at the start of the point,
    /// and the copy the point's command was limited with, committed at the step.
    current_limit: Option<CurrentLimit>,
    current_limit_now: Option<CurrentLimit>,
    current_measured: bool,
    /// `command_delay` = 1, and the command (torques, voltages) made at the last step for this
    /// point (None at the first point, whose command is made there).
    delayed: bool,
    pending: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Whether the log was told that the master's step differs from `sample_time`, and the
    /// message waiting for the logger.
    step_reported: bool,
    event: Option<String>,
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

fn vec3(v: &Values, var: fmi_layer::Var) -> Vector3<f64> {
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

    fn sampled(&self) -> bool {
        self.controller.design() == Design::Sampled
    }

    /// The reference at the point, and the one the feed-forward uses: the same, or in the
    /// sampled design with the quintic the mean over the held step, whose speed and
    /// acceleration are the exact differences (q_ref(t + h) − q_ref(t))/h and
    /// (q̇_ref(t + h) − q̇_ref(t))/h (docs/model.md §10).
    fn reference(&self, v: &Values) -> (Reference, Reference) {
        match &self.reference {
            ReferenceSource::Quintic(q) => {
                let now = q.at(self.time);
                if !self.sampled() {
                    return (now, now);
                }
                let h = self.step;
                let next = q.at(self.time + h);
                let mean = Reference {
                    q: now.q,
                    qd: (next.q - now.q) / h,
                    qdd: (next.qd - now.qd) / h,
                };
                (now, mean)
            }
            ReferenceSource::External => {
                let r = Reference {
                    q: vec3(v, Q_REF_IN),
                    qd: vec3(v, QD_REF_IN),
                    qdd: vec3(v, QDD_REF_IN),
                };
                (r, r)
            }
        }
    }

    fn write_outputs(&mut self, v: &mut Values) {
        self.y = thesis_state(&vec3(v, Q_MEAS), &vec3(v, QD_MEAS));
        if !self.in_sync {
            self.current.assign_from(&self.committed);
            self.in_sync = true;
        }
        let update = self.steps.is_multiple_of(self.gain_update_every);
        let (sampled, h) = (self.sampled(), self.step);
        if update {
            self.in_sync = false;
        }
        // Failures are counted in the gain states; the previous gain stays in use.
        self.x_point = match &self.observer {
            Some(obs) => {
                let prior = self.estimate.x_hat;
                if update {
                    let gains = &mut self.current.observer;
                    let _ = if sampled {
                        obs.update_gain_sampled(&prior, gains, h)
                    } else {
                        obs.update_gain(&prior, gains)
                    };
                }
                if sampled {
                    obs.correct(&prior, &self.y, self.current.observer.gain.as_ref())
                } else {
                    prior
                }
            }
            None => self.y,
        };
        let x = self.x_point;
        if update {
            let _ = self
                .controller
                .update_gain(&x, &mut self.current.controller, h);
        }
        self.disturbance_now = self.disturbance.map(|mut d| {
            let correction = self.speed_correction();
            d.learn(
                &self.nominal().mass_matrix(&x),
                correction.as_ref(),
                self.step,
            );
            d
        });
        let d_hat = self.disturbance_now.map(|d| d.d_hat);
        v.set_array(D_HAT, d_hat.unwrap_or_default().into());
        let references = self.reference(v);
        let r = references.0;
        (self.tau, self.volts) = match self.pending {
            Some(command) => command,
            None => {
                let current = self.current_measured.then(|| vec3(v, I_MEAS));
                let gain = self.current.controller.gain;
                self.command(
                    &x,
                    references,
                    gain.as_ref(),
                    d_hat.as_ref(),
                    current.as_ref(),
                )
            }
        };
        let (q, qd) = split(&x);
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

    /// The command for the state `x` and the point's `(reference, feed-forward reference)`
    /// (see [`Self::reference`]): the law's torques with the gain and the disturbance estimate
    /// given and, driving motors, their voltages within the current limit (learned from the
    /// measured currents `current` when given).
    fn command(
        &mut self,
        x: &Vector6,
        (r, feedforward): (Reference, Reference),
        gain: Option<&Gain>,
        d_hat: Option<&Vector3<f64>>,
        current: Option<&Vector3<f64>>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let tau = self.controller.torque(x, &r, &feedforward, gain, d_hat);
        let qd = split(x).1;
        let volts = match &self.motors {
            Some(m) => {
                let wanted = voltage(m, &tau, &qd);
                match self.current_limit {
                    Some(mut limit) => {
                        let limited = limit.limit(&wanted, &qd, &self.angle_speeds(), current);
                        self.current_limit_now = Some(limit);
                        limited
                    }
                    None => wanted,
                }
            }
            None => Vector3::zeros(),
        };
        (tau, volts)
    }

    /// The measured angles' difference quotients over the last step (NaN where an angle is not
    /// measured, or at the first point): a speed estimate the observer's start transient does
    /// not disturb, for the current limit without a measured current.
    fn angle_speeds(&self) -> Vector3<f64> {
        let (q, _) = split(&self.y);
        Vector3::from_fn(|k, _| match &self.last_angles {
            Some(last) if self.angles_measured[k] => (q[k] - last[k]) / self.step,
            _ => f64::NAN,
        })
    }

    /// The nominal model the estimates predict with.
    fn nominal(&self) -> &NominalModel {
        match &self.observer {
            Some(obs) => obs.model(),
            None => &self.predictor,
        }
    }

    /// The speed correction Δq̇ the state estimator makes at this point (docs/model.md §12): the
    /// sampled observer's x̂ − x̂⁻, the continuous observer's correction over the coming step,
    /// or the measured speeds against their prediction from the last point (None at the first
    /// point without the observer: nothing was predicted).
    fn speed_correction(&self) -> Option<Vector3<f64>> {
        let correction = match &self.observer {
            Some(_) if self.sampled() => self.x_point - self.estimate.x_hat,
            Some(obs) => {
                let gain = self.current.observer.gain;
                obs.correction_rate(&self.estimate.x_hat, &self.y, gain.as_ref(), self.step)
                    * self.step
            }
            None => self.y - self.prediction.as_ref()?.x_hat,
        };
        Some(split(&correction).1)
    }

    /// The step just taken becomes the one the sampled design and the current limit assume;
    /// with the sampled design, the first that differs from `sample_time` is reported once.
    fn track_step(&mut self, h: f64) {
        if let Some(limit) = &mut self.current_limit {
            limit.set_step(h);
        }
        if self.sampled()
            && !self.step_reported
            && (h - self.sample_time).abs() > 1e-9 * self.sample_time
        {
            self.step_reported = true;
            self.event = Some(format!(
                "the communication step {h} s differs from sample_time = {} s: the sampled design uses the master's step from the next point on",
                self.sample_time
            ));
        }
        self.step = h;
    }
}

/// The model identifier (and name): the shared object's and the GUID's.
const IDENTIFIER: &str = "SdreController";

/// The version of the FMU state's layout: raise it whenever a field of the model (and so of a
/// serialized state) is added, removed or retyped; the GUID changes with it.
const STATE_VERSION: u32 = 7;

impl Model for SdreControllerFmu {
    const INFO: ModelInfo = ModelInfo {
        model_name: IDENTIFIER,
        model_identifier: IDENTIFIER,
        // Derived from the variable table and the state version: a serialized state names the
        // GUID it was made by, and another GUID is refused.
        guid: fmi_layer::guid!(IDENTIFIER, TABLE, STATE_VERSION),
        instantiation_token: fmi_layer::instantiation_token!(IDENTIFIER, TABLE, STATE_VERSION),
        state_version: STATE_VERSION,
        description: "SDRE tracking controller with SDRE state observer and quintic reference for the three-joint arm (docs/model.md 6-8)",
        version: env!("CARGO_PKG_VERSION"),
        author: arm_interface::AUTHOR,
        default_experiment: arm_interface::DEFAULT_EXPERIMENT,
        documentation: include_str!("documentation.html"),
        variables: TABLE,
    };

    /// The FMI 3.0 edition's sample clock ticks every sample_time (docs/interface.md, FMI 3.0).
    const SAMPLE_PERIOD: Option<fmi_layer::Var> = Some(SAMPLE_TIME);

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
        let design = match v.integer(DESIGN) {
            0 => Design::Sampled,
            1 => Design::Continuous,
            other => {
                return Err(format!(
                    "design = {other}: choose 0 (sampled) or 1 (continuous)"
                ))
            }
        };
        let sample_time = v.real(SAMPLE_TIME);
        check("sample_time", sample_time, Rule::Positive).map_err(|e| e.to_string())?;
        let delayed = v.integer(COMMAND_DELAY) == 1;
        if delayed && v.boolean(CURRENT_MEASURED) {
            return Err("command_delay = 1 with current_measured = true: the current limit learns from the current the point's own command drives, which a delayed command does not; set current_measured = false".into());
        }
        let t_dist: [f64; 3] = v.array(T_DIST);
        for (k, t) in t_dist.iter().enumerate() {
            check(&format!("T_dist[{}]", k + 1), *t, Rule::Positive).map_err(|e| e.to_string())?;
        }
        let controller =
            SdreController::new(dynamics, q_diag, v.array(R_WEIGHT), design, motors.as_ref());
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
            x_point: x_hat0,
            reference: reference_source(v, &params.arm)?,
            step: sample_time,
            sample_time,
            current_limit: motors
                .filter(|_| v.boolean(LIMIT_CURRENT))
                .map(|m| CurrentLimit::new(m, sample_time)),
            current_limit_now: None,
            disturbance: v
                .boolean(ESTIMATE_DISTURBANCE)
                .then(|| DisturbanceEstimate::new(t_dist)),
            disturbance_now: None,
            predictor: NominalModel::new(dynamics, motors.map_or(Drive::Torques, Drive::Motors)),
            prediction: None,
            last_angles: None,
            angles_measured: [measured[0], measured[2], measured[4]],
            current_measured: v.boolean(CURRENT_MEASURED),
            delayed,
            pending: None,
            step_reported: false,
            event: None,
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

    fn do_step(&mut self, v: &mut Values, t: f64, h: f64) -> Result<(), StepFailure> {
        let u = if self.motors.is_some() {
            self.volts
        } else {
            self.tau
        };
        let d = self.disturbance_now.map(|d| d.d_hat).unwrap_or_default();
        // The state predicted for the next point.
        let predicted = if let Some(obs) = &self.observer {
            let result = if self.controller.design() == Design::Sampled {
                self.estimate.x_hat = self.x_point;
                obs.predict(&mut self.estimate, &u, &d, t, h)
            } else {
                let gain = self.current.observer.gain;
                obs.advance(&mut self.estimate, &u, &d, &self.y, gain.as_ref(), t, h)
            };
            result.map_err(|e| StepFailure::Error(format!("observer: {e}")))?;
            Some(self.estimate.x_hat)
        } else if self.disturbance.is_some() || self.delayed {
            // The measurement's prediction for the next point, from this one.
            let prediction = self.prediction.get_or_insert_with(|| Estimate::new(self.y));
            prediction.x_hat = self.y;
            self.predictor
                .integrate(prediction, &u, &d, &Vector6::zeros(), t, h)
                .map_err(|e| StepFailure::Error(format!("prediction: {e}")))?;
            Some(prediction.x_hat)
        } else {
            None
        };
        if self.disturbance_now.is_some() {
            self.disturbance = self.disturbance_now.take();
        }
        if !self.in_sync {
            // The updated gains become the committed ones; the old ones are brought up to date
            // at the next point.
            std::mem::swap(&mut self.committed, &mut self.current);
        }
        if self.current_limit_now.is_some() {
            self.current_limit = self.current_limit_now.take();
        }
        self.steps += 1;
        self.time = t + h;
        self.track_step(h);
        if let (true, Some(x_next)) = (self.delayed, predicted) {
            // The next point's command, from the state predicted for it (docs/model.md §13).
            let gain = self.committed.controller.gain;
            let d_hat = self.disturbance.map(|d| d.d_hat);
            let references = self.reference(v);
            self.pending =
                Some(self.command(&x_next, references, gain.as_ref(), d_hat.as_ref(), None));
            self.current_limit = self.current_limit_now.take();
        }
        self.last_angles = Some(split(&self.y).0);
        Ok(())
    }

    fn take_event(&mut self) -> Option<String> {
        self.event.take()
    }
}

fmi_layer::export_fmi2!(SdreControllerFmu);
fmi_layer::export_fmi3!(SdreControllerFmu);

fmi_layer::pin_interface!(SdreControllerFmu);
