//! The discrete-time regulator: the SDRE controller, its state estimate (the SDRE observer or
//! the measurements), the disturbance estimate, the current limit and the delayed command put
//! together into the loop one communication point runs (docs/model.md §7–13), without FMI.
//!
//! At each point t_k the caller hands [`Regulator::command`] the measurements y_k and gets the
//! command, computed from y_k (or from the estimate x̂(t_k)) and the reference at t_k;
//! [`Regulator::advance`] then moves the estimate and the reference to t_k + h with the
//! command held. Calling `command` again at the same point recomputes from the state at the
//! start of the point (nothing is counted twice): an FMI master may read the outputs as often
//! as it likes.
//!
//! The design ([`Design`]) is the thesis's continuous-time one or (the default) the
//! sampled-data design for the step h in use (docs/model.md §10): h is the last `advance`'s
//! step, `sample_time` before the first. With the observer, the sampled design corrects the
//! prediction with y_k at the point, so the command of t_k uses y_k, and predicts over the
//! step with the command held.
//!
//! With `command_delay` (docs/model.md §13) the command of t_k is the one made at the step into
//! t_k, from y_{k−1} and the state predicted for t_k with the command already sent: it no
//! longer depends on the point's measurements (but at the first), so a Jacobi master and a
//! master in docs/interface.md's order drive the same loop.

use crate::controller::{voltage, Design, GainState, SdreController};
use crate::current_limit::{CurrentLimit, Samples};
use crate::disturbance::DisturbanceEstimate;
use crate::gain_policy::{GainMeasure, KeptGain};
use crate::observer::{Drive, Estimate, NominalModel, ObserverGain, SdreObserver};
use crate::riccati::Matrix6;
use crate::sdc::{split, thesis_state, Gain, SdcBlocks, Vector6};
use crate::trajectory::{Quintic, Reference};
use arm_model::arm::ArmDynamics;
use arm_model::params::{check, MotorParams, PlantParams, Rule};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Where the reference comes from. (Held by value; the enum's size does not matter here.)
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum ReferenceSource {
    Quintic(Quintic),
    /// Given with each measurement ([`Measurement::reference`]).
    External,
}

/// What the regulator is configured with: the SdreController FMU's parameters
/// (docs/interface.md), whose variable table holds their defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// The nominal model's parameters.
    pub plant: PlantParams,
    /// Drive the motors' voltages (else joint torques, with the bare arm as the model).
    pub drive_motors: bool,
    /// State weights in thesis order, input weights per joint.
    pub q_weight: [f64; 6],
    pub r_weight: [f64; 3],
    pub design: Design,
    /// The step the sampled design assumes before the first `advance`.
    pub sample_time: f64,
    pub use_observer: bool,
    /// Which states are measured (thesis order).
    pub measured: [bool; 6],
    pub q_obs: [f64; 6],
    pub r_obs: [f64; 6],
    /// The initial estimate (thesis order).
    pub x_hat0: [f64; 6],
    pub reference: ReferenceSource,
    /// The current limit (motor mode; docs/model.md §11), and whether it learns from measured
    /// currents.
    pub limit_current: bool,
    pub current_measured: bool,
    /// The disturbance estimate (docs/model.md §12) and its time constants.
    pub estimate_disturbance: bool,
    pub t_dist: [f64; 3],
    /// The command one step late (docs/model.md §13).
    pub command_delay: bool,
    /// Gains recomputed at most every n points.
    pub gain_update_every: u64,
    /// The error-controlled policy's bound (docs/model.md §16): a gain is recomputed when
    /// keeping it would change its feedback term by more than this fraction of the command
    /// (the controller) or of the estimate (the observer); 0 recomputes at every point.
    pub gain_tolerance: f64,
    /// What the policy measures for the controller's gain (the drift, or the Riccati residual).
    pub gain_measure: GainMeasure,
}

/// The defaults of [`Config`]: the SdreController FMU's variable table takes its start values
/// from here.
pub mod defaults {
    /// Thesis 6.47–6.48 (Table 5).
    pub const Q_WEIGHT: [f64; 6] = [2000.0, 1.0, 315.0, 1.0, 215.0, 1.0];
    pub const R_WEIGHT: f64 = 0.05;
    /// Positions only (docs/model.md §8, the encoder case).
    pub const MEASURED: [bool; 6] = [true, false, true, false, true, false];
    /// docs/model.md §8 and §12 (retuned with the disturbance estimate).
    pub const Q_OBS: [f64; 6] = [1.0, 1e5, 1.0, 1e5, 1.0, 1e5];
    pub const R_OBS: f64 = 1e-4;
    pub const SAMPLE_TIME: f64 = 1e-3;
    pub const USE_OBSERVER: bool = true;
    pub const LIMIT_CURRENT: bool = true;
    pub const CURRENT_MEASURED: bool = false;
    pub const ESTIMATE_DISTURBANCE: bool = true;
    /// docs/model.md §12.
    pub const T_DIST: f64 = 0.02;
    pub const GAIN_UPDATE_EVERY: u64 = 1;
    /// docs/model.md §16.
    pub const GAIN_TOLERANCE: f64 = 1e-7;
}

impl Config {
    /// The defaults (module [`defaults`]: motor drive, the sampled design, the observer on
    /// positions, the current limit and the disturbance estimate) for the nominal `plant` and
    /// the `reference`.
    pub fn new(plant: PlantParams, reference: ReferenceSource) -> Self {
        Config {
            plant,
            drive_motors: true,
            q_weight: defaults::Q_WEIGHT,
            r_weight: [defaults::R_WEIGHT; 3],
            design: Design::Sampled,
            sample_time: defaults::SAMPLE_TIME,
            use_observer: defaults::USE_OBSERVER,
            measured: defaults::MEASURED,
            q_obs: defaults::Q_OBS,
            r_obs: [defaults::R_OBS; 6],
            x_hat0: [0.0; 6],
            reference,
            limit_current: defaults::LIMIT_CURRENT,
            current_measured: defaults::CURRENT_MEASURED,
            estimate_disturbance: defaults::ESTIMATE_DISTURBANCE,
            t_dist: [defaults::T_DIST; 3],
            command_delay: false,
            gain_update_every: defaults::GAIN_UPDATE_EVERY,
            gain_tolerance: defaults::GAIN_TOLERANCE,
            gain_measure: GainMeasure::default(),
        }
    }
}

/// The measurements of one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Angles and speeds; only the `measured` ones are used.
    pub q: Vector3<f64>,
    pub qd: Vector3<f64>,
    /// The motors' currents, used with `current_measured`.
    pub current: Vector3<f64>,
    /// The reference of the point, used with [`ReferenceSource::External`].
    pub reference: Reference,
}

/// The command of one point and what the regulator knows there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// The joint torques of the law, and the motors' voltages that deliver them (zero when
    /// driving torques).
    pub tau: Vector3<f64>,
    pub volts: Vector3<f64>,
    /// The state the command used: the estimate, or the measurement without the observer.
    pub q_hat: Vector3<f64>,
    pub qd_hat: Vector3<f64>,
    /// The reference at the point.
    pub reference: Reference,
    /// The disturbance estimate subtracted (zero without it).
    pub d_hat: Vector3<f64>,
    /// Relative residual of the controller's last Riccati solve.
    pub riccati_residual: f64,
    /// Gain updates (controller and observer) that kept the previous gain.
    pub gain_fallbacks: u32,
    /// Successful gain updates (controller and observer) so far.
    pub gain_updates: u32,
    pub controllable: bool,
    /// True without the observer.
    pub observable: bool,
}

/// Gains and diagnostics of the controller and the observer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
struct Gains {
    controller: GainState,
    observer: ObserverGain,
    /// What the gain policy knows of each (docs/model.md §16).
    controller_kept: KeptGain,
    observer_kept: KeptGain,
}

impl Gains {
    /// `*self = *source` at a fraction of the cost: it runs at every point after an update,
    /// and the 3.8 kB factorizations inside the histories change only when they are refreshed.
    fn assign_from(&mut self, source: &Gains) {
        let Gains {
            controller,
            observer,
            controller_kept,
            observer_kept,
        } = source;
        self.controller.assign_from(controller);
        self.observer.assign_from(observer);
        (self.controller_kept, self.observer_kept) = (*controller_kept, *observer_kept);
    }
}

/// The regulator's whole state, Clone and serde (an FMU state stores it).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Regulator {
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
    /// The external reference of the current point.
    external: Option<Reference>,
    /// The step the sampled design designs for: `sample_time`, then the last step's.
    step: f64,
    sample_time: f64,
    /// The disturbance estimate at the start of the point and after the point's correction
    /// (committed at the step).
    disturbance: Option<DisturbanceEstimate>,
    disturbance_now: Option<DisturbanceEstimate>,
    /// The measured angles of the last point, and which angles are measured.
    last_angles: Option<Vector3<f64>>,
    angles_measured: [bool; 3],
    /// Without the observer: the model the disturbance estimate predicts the measurements with,
    /// and the prediction of this point's from the last.
    predictor: NominalModel,
    prediction: Option<Estimate>,
    /// The current limit as at the start of the point, and what the point's command taught it,
    /// committed at the step.
    current_limit: Option<CurrentLimit>,
    current_limit_now: Option<Samples>,
    current_measured: bool,
    /// `command_delay`, and the command (torques, voltages) made at the last step for this
    /// point (None at the first point, whose command is made there).
    delayed: bool,
    pending: Option<(Vector3<f64>, Vector3<f64>)>,
    /// Whether the caller was told that its step differs from `sample_time`, and the message
    /// waiting to be taken.
    step_reported: bool,
    notice: Option<String>,
    gain_update_every: u64,
    gain_tolerance: f64,
    gain_measure: GainMeasure,
    /// Steps completed.
    steps: u64,
    time: f64,
    /// Gains at the start of the current point, and the working copy its update is made in.
    /// Boxed, so that committing an update at the step swaps two pointers.
    committed: Box<Gains>,
    current: Box<Gains>,
    /// Whether `current` equals `committed` (no update made in it since they were last
    /// synchronised). Not stored: a restored state synchronises once more.
    #[serde(skip)]
    in_sync: bool,
    /// The command and measurement of the current point (held over the step), and the torque
    /// command of the last point (the gain policy's scale).
    tau: Vector3<f64>,
    tau_last: Vector3<f64>,
    volts: Vector3<f64>,
    y: Vector6,
}

/// The weights' checks: R > 0, and R_obs > 0 where measured.
fn check_weights(config: &Config) -> Result<(), String> {
    for (k, r) in config.r_weight.iter().enumerate() {
        check(&format!("R[{}]", k + 1), *r, Rule::Positive).map_err(|e| e.to_string())?;
    }
    for (k, r) in config.r_obs.iter().enumerate() {
        if config.measured[k] {
            check(&format!("R_obs[{}]", k + 1), *r, Rule::Positive).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

impl Regulator {
    /// The regulator of `config` starting at `start_time`; a parameter that makes no sense is
    /// refused with a message that names it.
    pub fn new(config: &Config, start_time: f64) -> Result<Self, String> {
        let params = &config.plant;
        let motors = config.drive_motors.then_some(params.motors);
        let dynamics = ArmDynamics::new(params, motors.as_ref()).map_err(|e| e.to_string())?;
        let measured = config.measured;
        check_weights(config)?;
        let sample_time = config.sample_time;
        check("sample_time", sample_time, Rule::Positive).map_err(|e| e.to_string())?;
        let delayed = config.command_delay;
        if delayed && config.current_measured {
            return Err("command_delay = 1 with current_measured = true: the current limit learns from the current the point's own command drives, which a delayed command does not; set current_measured = false".into());
        }
        if !(config.gain_tolerance >= 0.0 && config.gain_tolerance.is_finite()) {
            return Err(format!(
                "gain_tolerance = {}: must be finite and >= 0 (0 recomputes the gains at every point)",
                config.gain_tolerance
            ));
        }
        for (k, t) in config.t_dist.iter().enumerate() {
            check(&format!("T_dist[{}]", k + 1), *t, Rule::Positive).map_err(|e| e.to_string())?;
        }
        let controller = SdreController::new(
            dynamics,
            config.q_weight,
            config.r_weight,
            config.design,
            motors.as_ref(),
        );
        let x_hat0 = Vector6::from(config.x_hat0);
        let drive = motors.map_or(Drive::Torques, Drive::Motors);
        let observer = if config.use_observer {
            if !measured.contains(&true) {
                return Err(
                    "measured[1..6] are all false: the observer needs at least one measured state"
                        .into(),
                );
            }
            let obs = SdreObserver::new(dynamics, drive, measured, config.q_obs, config.r_obs);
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
        Ok(Regulator {
            controller,
            motors,
            observer,
            estimate: Estimate::new(x_hat0),
            x_point: x_hat0,
            reference: config.reference,
            external: None,
            step: sample_time,
            sample_time,
            current_limit: motors
                .filter(|_| config.limit_current)
                .map(|m| CurrentLimit::new(m, sample_time)),
            current_limit_now: None,
            disturbance: config
                .estimate_disturbance
                .then(|| DisturbanceEstimate::new(config.t_dist)),
            disturbance_now: None,
            predictor: NominalModel::new(dynamics, drive),
            prediction: None,
            last_angles: None,
            angles_measured: [measured[0], measured[2], measured[4]],
            current_measured: config.current_measured,
            delayed,
            pending: None,
            step_reported: false,
            notice: None,
            gain_update_every: config.gain_update_every.max(1),
            gain_tolerance: config.gain_tolerance,
            gain_measure: config.gain_measure,
            steps: 0,
            time: start_time,
            committed: Box::default(),
            current: Box::default(),
            in_sync: true,
            tau: Vector3::zeros(),
            tau_last: Vector3::zeros(),
            volts: Vector3::zeros(),
            y: Vector6::zeros(),
        })
    }

    fn uses_observer(&self) -> bool {
        self.observer.is_some()
    }

    fn sampled(&self) -> bool {
        self.controller.design() == Design::Sampled
    }

    /// The command of the point with the measurements `m` (module documentation).
    pub fn command(&mut self, m: &Measurement) -> Command {
        self.y = thesis_state(&m.q, &m.qd);
        self.external = Some(m.reference);
        if !self.in_sync {
            self.current.assign_from(&self.committed);
            self.in_sync = true;
        }
        let scheduled = self.steps.is_multiple_of(self.gain_update_every);
        let (sampled, h, tolerance) = (self.sampled(), self.step, self.gain_tolerance);
        // Failures are counted in the gain states; the previous gain stays in use.
        self.x_point = match &self.observer {
            Some(obs) => {
                let prior = self.estimate.x_hat;
                let gains = &mut *self.current;
                if scheduled {
                    // A(x̂⁻) once, for the policy and the update.
                    let a = obs.sdc(&prior);
                    let update = tolerance == 0.0
                        || observer_stale(
                            obs,
                            gains,
                            a.as_ref(),
                            &prior,
                            &self.y,
                            &self.tau_last,
                            sampled,
                            h,
                            tolerance,
                        );
                    if update {
                        self.in_sync = false;
                        let g = &mut gains.observer;
                        let result = if sampled {
                            obs.update_gain_sampled_with(a.as_ref(), g, h)
                        } else {
                            obs.update_gain_with(a.as_ref(), g)
                        };
                        if result.is_ok() {
                            gains.observer_kept.record(a, h);
                        }
                    }
                }
                if sampled {
                    obs.correct(&prior, &self.y, gains.observer.gain.as_ref())
                } else {
                    prior
                }
            }
            None => self.y,
        };
        let x = self.x_point;
        let references = self.reference();
        let gains = &mut *self.current;
        if scheduled {
            // The SDC's blocks at x once, for the policy and the update.
            let blocks = self.controller.sdc_blocks(&x);
            let update = tolerance == 0.0
                || controller_stale(
                    &self.controller,
                    self.gain_measure,
                    gains,
                    blocks.as_ref(),
                    &x,
                    &references.0,
                    &self.tau_last,
                    h,
                    tolerance,
                );
            if update {
                self.in_sync = false;
                let state = &mut gains.controller;
                if self
                    .controller
                    .update_gain_with(blocks.as_ref(), state, h)
                    .is_ok()
                {
                    let closed_loop = blocks
                        .zip(state.gain)
                        .map(|(b, k)| self.controller.closed_loop(&b, &k));
                    gains.controller_kept.record(closed_loop, h);
                }
            }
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
        (self.tau, self.volts) = match self.pending {
            Some(command) => command,
            None => {
                let current = self.current_measured.then_some(m.current);
                let gain = self.current.controller.gain;
                self.law(
                    &x,
                    references,
                    gain.as_ref(),
                    d_hat.as_ref(),
                    current.as_ref(),
                )
            }
        };
        let (q_hat, qd_hat) = split(&x);
        let g = &self.current;
        Command {
            tau: self.tau,
            volts: self.volts,
            q_hat,
            qd_hat,
            reference: references.0,
            d_hat: d_hat.unwrap_or_default(),
            riccati_residual: g.controller.residual,
            gain_fallbacks: g.controller.fallbacks + g.observer.fallbacks,
            gain_updates: g.controller_kept.updates + g.observer_kept.updates,
            controllable: g.controller.controllable,
            observable: !self.uses_observer() || g.observer.observable,
        }
    }

    /// Advances the regulator over [t, t + h] with the point's command held: the estimate's
    /// prediction, the commit of the point's gains, disturbance estimate and current limit,
    /// and, with `command_delay`, the next point's command.
    pub fn advance(&mut self, t: f64, h: f64) -> Result<(), String> {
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
            result.map_err(|e| format!("observer: {e}"))?;
            Some(self.estimate.x_hat)
        } else if self.disturbance.is_some() || self.delayed {
            // The measurement's prediction for the next point, from this one.
            let prediction = self.prediction.get_or_insert_with(|| Estimate::new(self.y));
            prediction.x_hat = self.y;
            self.predictor
                .integrate(prediction, &u, &d, &Vector6::zeros(), t, h)
                .map_err(|e| format!("prediction: {e}"))?;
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
        self.commit_current_limit();
        self.tau_last = self.tau;
        self.steps += 1;
        self.time = t + h;
        self.track_step(h);
        if let (true, Some(x_next)) = (self.delayed, predicted) {
            // The next point's command, from the state predicted for it (docs/model.md §13).
            let gain = self.committed.controller.gain;
            let d_hat = self.disturbance.map(|d| d.d_hat);
            let references = self.reference();
            self.pending = Some(self.law(&x_next, references, gain.as_ref(), d_hat.as_ref(), None));
            self.commit_current_limit();
        }
        self.last_angles = Some(split(&self.y).0);
        Ok(())
    }

    /// Keeps what the last command taught the current limit.
    fn commit_current_limit(&mut self) {
        if let (Some(limit), Some(learned)) =
            (&mut self.current_limit, self.current_limit_now.take())
        {
            limit.commit(learned);
        }
    }

    /// With `command_delay`, the command (torques, voltages) the next [`Self::command`] returns
    /// whatever its measurements: the one made at the last step for this point (docs/model.md
    /// §13). None without the delay and at the first point.
    pub fn pending_command(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.pending
    }

    /// A message for the caller's log, once: the step differs from `sample_time`.
    pub fn take_notice(&mut self) -> Option<String> {
        self.notice.take()
    }

    /// The reference at the point, and the one the feed-forward uses: the same, or in the
    /// sampled design with the quintic the mean over the held step, whose speed and
    /// acceleration are the exact differences (q_ref(t + h) − q_ref(t))/h and
    /// (q̇_ref(t + h) − q̇_ref(t))/h (docs/model.md §10).
    fn reference(&self) -> (Reference, Reference) {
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
                let r = self.external.unwrap_or(Reference {
                    q: Vector3::zeros(),
                    qd: Vector3::zeros(),
                    qdd: Vector3::zeros(),
                });
                (r, r)
            }
        }
    }

    /// The command for the state `x` and the point's `(reference, feed-forward reference)`
    /// (see [`Self::reference`]): the law's torques with the gain and the disturbance estimate
    /// given and, driving motors, their voltages within the current limit (learned from the
    /// measured currents `current` when given).
    fn law(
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
                match &self.current_limit {
                    Some(limit) => {
                        let (limited, learned) =
                            limit.limit(&wanted, &qd, &self.angle_speeds(), current);
                        self.current_limit_now = Some(learned);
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
            self.notice = Some(format!(
                "the communication step {h} s differs from sample_time = {} s: the sampled design uses the master's step from the next point on",
                self.sample_time
            ));
        }
        self.step = h;
    }
}

/// Whether the observer's kept gain must be recomputed at the prediction `prior`, with its
/// SDC `a` there, and the measurement `y` (docs/model.md §16): the error of its correction, as
/// the controller's gain turns it into torque over the estimate's memory, against the last
/// point's torque command `tau`.
#[allow(clippy::too_many_arguments)]
fn observer_stale(
    obs: &SdreObserver,
    gains: &Gains,
    a: Option<&Matrix6>,
    prior: &Vector6,
    y: &Vector6,
    tau: &Vector3<f64>,
    sampled: bool,
    h: f64,
    tolerance: f64,
) -> bool {
    let (Some(l), Some(k)) = (&gains.observer.gain, &gains.controller.gain) else {
        return true;
    };
    // The correction the kept gain makes at this point (the continuous design's over the step,
    // to first order).
    let correction = obs.correct(prior, y, Some(l)) - prior;
    let per_step = if sampled { 1.0 } else { h };
    // An error in the estimate stays for about the estimate's memory: 1/L_ii steps for the
    // measured state corrected least per step (L's diagonal on the measured states).
    let memory = (0..6)
        .filter(|i| l[(*i, *i)] != 0.0)
        .map(|i| 1.0 / (l[(i, i)] * per_step).abs())
        .fold(1.0, f64::max);
    let feedback = (k * correction * per_step).norm() * memory;
    gains
        .observer_kept
        .stale(a, h, feedback, tau.norm(), tolerance)
}

/// Whether the controller's kept gain must be recomputed at `x`, with its SDC `blocks` there
/// and the reference `r` (docs/model.md §16): by the drift, its feedback's error against the
/// last point's torque command `tau`; by the residual, the kept solution's under this pair.
#[allow(clippy::too_many_arguments)]
fn controller_stale(
    controller: &SdreController,
    measure: GainMeasure,
    gains: &Gains,
    blocks: Option<&SdcBlocks>,
    x: &Vector6,
    r: &Reference,
    tau: &Vector3<f64>,
    h: f64,
    tolerance: f64,
) -> bool {
    if measure == GainMeasure::Residual {
        return blocks
            .is_none_or(|b| controller.kept_residual(b, &gains.controller, h) > tolerance);
    }
    let Some(k) = &gains.controller.gain else {
        return true;
    };
    let feedback = k * (x - thesis_state(&r.q, &r.qd));
    let closed_loop = blocks.map(|b| controller.closed_loop(b, k));
    gains.controller_kept.stale(
        closed_loop.as_ref(),
        h,
        feedback.norm(),
        tau.norm(),
        tolerance,
    )
}
