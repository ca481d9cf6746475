//! A Model Exchange plant stepped like a Co-Simulation one: between communication points the
//! master integrates it, its inputs held as set at the point, with the project's adaptive
//! Dormand–Prince 5(4) (arm-model's `ode`, ArmPlant's own integrator in Co-Simulation) at one
//! tolerance, relative and absolute. The step-size proposal is kept from one communication step to
//! the next, as ArmPlant's fmi2DoStep keeps it.
//!
//! The calling sequence (FMI 2.0 §3.2.3, FMI 3.0 §3.2): after fmi2ExitInitializationMode (the
//! instance is then in Event Mode) the event iteration (fmi2NewDiscreteStates until no new
//! discrete states are needed), fmi2EnterContinuousTimeMode and the initial states; at every
//! evaluation of the right-hand side fmi2SetTime, fmi2SetContinuousStates, fmi2GetDerivatives;
//! at the end of each integration (a communication point, or a time event) the accepted time and
//! states are set and fmi2CompletedIntegratorStep called. A time event (nextEventTime) stops the
//! integration there; it, or an enterEventMode that fmi2CompletedIntegratorStep asks for, is
//! handled with fmi2EnterEventMode, the event iteration (states re-read where they changed) and
//! fmi2EnterContinuousTimeMode. FMI 3.0 the same with fmi3UpdateDiscreteStates.
//!
//! Limits: the integrator runs a whole interval per call (its API has no per-step hook), so
//! fmi2CompletedIntegratorStep is called once per interval, not after each of its internal
//! steps (as fmpy's CVode loop does with its output points); state events are not located, so a
//! plant with event indicators is refused (lib.rs); at most [`MAX_STATES`] continuous states (the
//! integrator works on statically sized vectors).

use arm_model::ode::{Dopri5, Tolerance};
use arm_model::SVector;
use fmi::traits::FmiModelExchange;
use fmi::EventFlags;
use std::cell::RefCell;

/// Integrator steps allowed in one interval, as ArmPlant's fmi2DoStep allows.
const MAX_STEPS: u64 = 2_000_000;

/// Event iterations allowed at one instant before the plant is taken to loop forever.
const MAX_ITERATIONS: usize = 1000;

/// The most continuous states a Model Exchange plant may have (the integrator's vector sizes
/// compiled in).
pub const MAX_STATES: usize = 32;

/// An FMI call that failed: fmi2Discard (the integrator may retry with a smaller step), or an
/// error.
pub enum Failure {
    Discard(String),
    Error(String),
}

impl Failure {
    fn text(self) -> String {
        match self {
            Failure::Discard(e) | Failure::Error(e) => e,
        }
    }
}

fn failure<E: Into<fmi::Error>>(what: &str, e: E) -> Failure {
    let e: fmi::Error = e.into();
    let discard = matches!(
        e,
        fmi::Error::Fmi2Error(fmi::fmi2::Fmi2Error::Discard)
            | fmi::Error::Fmi3Error(fmi::fmi3::Fmi3Error::Discard)
    );
    let message = format!("{what}: {e}");
    if discard {
        Failure::Discard(message)
    } else {
        Failure::Error(message)
    }
}

/// The Model Exchange calls the integration makes, on an instance of either edition.
pub trait Calls {
    fn set_time(&mut self, t: f64) -> Result<(), Failure>;
    fn set_states(&mut self, x: &[f64]) -> Result<(), Failure>;
    fn get_states(&mut self, x: &mut [f64]) -> Result<(), Failure>;
    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), Failure>;
    /// (enterEventMode, terminateSimulation).
    fn completed_step(&mut self) -> Result<(bool, bool), Failure>;
    fn enter_event_mode(&mut self) -> Result<(), Failure>;
    fn update_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), Failure>;
    fn enter_continuous_time_mode(&mut self) -> Result<(), Failure>;
}

impl<T: FmiModelExchange> Calls for T {
    fn set_time(&mut self, t: f64) -> Result<(), Failure> {
        FmiModelExchange::set_time(self, t)
            .map(|_| ())
            .map_err(|e| failure(&format!("setTime({t})"), e))
    }

    fn set_states(&mut self, x: &[f64]) -> Result<(), Failure> {
        FmiModelExchange::set_continuous_states(self, x)
            .map(|_| ())
            .map_err(|e| failure("setContinuousStates", e))
    }

    fn get_states(&mut self, x: &mut [f64]) -> Result<(), Failure> {
        FmiModelExchange::get_continuous_states(self, x)
            .map(|_| ())
            .map_err(|e| failure("getContinuousStates", e))
    }

    fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), Failure> {
        FmiModelExchange::get_continuous_state_derivatives(self, dx)
            .map(|_| ())
            .map_err(|e| failure("getDerivatives", e))
    }

    fn completed_step(&mut self) -> Result<(bool, bool), Failure> {
        let (mut enter, mut terminate) = (false, false);
        FmiModelExchange::completed_integrator_step(self, true, &mut enter, &mut terminate)
            .map_err(|e| failure("completedIntegratorStep", e))?;
        Ok((enter, terminate))
    }

    fn enter_event_mode(&mut self) -> Result<(), Failure> {
        FmiModelExchange::enter_event_mode(self)
            .map(|_| ())
            .map_err(|e| failure("enterEventMode", e))
    }

    fn update_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), Failure> {
        FmiModelExchange::update_discrete_states(self, flags)
            .map(|_| ())
            .map_err(|e| failure("newDiscreteStates", e))
    }

    fn enter_continuous_time_mode(&mut self) -> Result<(), Failure> {
        FmiModelExchange::enter_continuous_time_mode(self)
            .map(|_| ())
            .map_err(|e| failure("enterContinuousTimeMode", e))
    }
}

/// Dormand–Prince on the plant's states, whatever their number (one size per implementation).
trait Stepper {
    fn integrate(
        &mut self,
        fmu: &mut dyn Calls,
        t0: f64,
        x: &mut [f64],
        t1: f64,
        tolerance: &Tolerance,
    ) -> Result<(), String>;
}

struct Fixed<const N: usize>(Dopri5);

/// What the right-hand side met: an error ends the integration (the right-hand side returns NaN
/// from then on, which the integrator cannot accept); a discard only makes it retry smaller.
#[derive(Default)]
struct Trouble {
    error: Option<String>,
    discard: Option<String>,
}

impl<const N: usize> Stepper for Fixed<N> {
    fn integrate(
        &mut self,
        fmu: &mut dyn Calls,
        t0: f64,
        x: &mut [f64],
        t1: f64,
        tolerance: &Tolerance,
    ) -> Result<(), String> {
        let cell = RefCell::new((fmu, Trouble::default()));
        let rhs = |t: f64, x: &SVector<f64, N>| -> SVector<f64, N> {
            let mut dx = SVector::<f64, N>::from_element(f64::NAN);
            let mut guard = cell.borrow_mut();
            let (fmu, trouble) = &mut *guard;
            if trouble.error.is_some() {
                return dx;
            }
            let evaluated = fmu
                .set_time(t)
                .and_then(|()| fmu.set_states(x.as_slice()))
                .and_then(|()| fmu.derivatives(dx.as_mut_slice()));
            match evaluated {
                Ok(()) => {}
                Err(Failure::Discard(e)) => {
                    dx.fill(f64::NAN);
                    trouble.discard = Some(e);
                }
                Err(Failure::Error(e)) => {
                    dx.fill(f64::NAN);
                    trouble.error = Some(e);
                }
            }
            dx
        };
        let mut state = SVector::<f64, N>::from_column_slice(x);
        let result = self.0.integrate(rhs, t0, &mut state, t1, tolerance);
        x.copy_from_slice(state.as_slice());
        let (_, trouble) = cell.into_inner();
        if let Some(e) = trouble.error {
            return Err(e);
        }
        result.map(|_| ()).map_err(|e| match trouble.discard {
            Some(d) => format!("{e} (the plant's last discarded call: {d})"),
            None => e.to_string(),
        })
    }
}

macro_rules! stepper_of_size {
    ($n:expr; $($k:literal)*) => {
        match $n {
            $($k => Some(Box::new(Fixed::<$k>(Dopri5::default())) as Box<dyn Stepper>),)*
            _ => None,
        }
    };
}

fn stepper(n: usize) -> Option<Box<dyn Stepper>> {
    stepper_of_size!(n; 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28
        29 30 31 32)
}

/// One run of a Model Exchange plant: the states, the integrator's memory, the next time event.
pub struct Run {
    /// None for a plant without continuous states.
    stepper: Option<Box<dyn Stepper>>,
    x: Vec<f64>,
    next_event: Option<f64>,
    tolerance: Tolerance,
}

impl Run {
    /// Starts the run of an instance just out of Initialization Mode (in Event Mode): the event
    /// iteration, Continuous-Time Mode, the initial states. `states` is the number of continuous
    /// states, `tolerance` the integrator's relative and absolute tolerance.
    pub fn start(fmu: &mut dyn Calls, states: usize, tolerance: f64) -> Result<Run, String> {
        if states > MAX_STATES {
            return Err(format!(
                "{states} continuous states: arm-master integrates Model Exchange plants of at \
                 most {MAX_STATES}; use the plant's Co-Simulation interface if it has one"
            ));
        }
        if !(tolerance > 0.0 && tolerance.is_finite()) {
            return Err(format!(
                "the integration tolerance must be > 0 (got {tolerance})"
            ));
        }
        let mut run = Run {
            stepper: if states == 0 { None } else { stepper(states) },
            x: vec![0.0; states],
            next_event: None,
            tolerance: Tolerance {
                rel: tolerance,
                abs: tolerance,
                max_steps: MAX_STEPS,
            },
        };
        run.event_iteration(fmu, 0.0)?;
        if states > 0 {
            fmu.get_states(&mut run.x).map_err(Failure::text)?;
        }
        Ok(run)
    }

    /// The event iteration at `t` (the instance in Event Mode), then Continuous-Time Mode; the
    /// states re-read where the plant changed them.
    fn event_iteration(&mut self, fmu: &mut dyn Calls, t: f64) -> Result<(), String> {
        let mut flags = EventFlags::default();
        let mut changed = false;
        for _ in 0..MAX_ITERATIONS {
            flags.reset();
            fmu.update_discrete_states(&mut flags)
                .map_err(Failure::text)?;
            if flags.terminate_simulation {
                return Err(format!(
                    "the plant asked to terminate the simulation at t = {t}"
                ));
            }
            changed |= flags.values_of_continuous_states_changed;
            if !flags.discrete_states_need_update {
                self.next_event = flags.next_event_time;
                fmu.enter_continuous_time_mode().map_err(Failure::text)?;
                if changed && !self.x.is_empty() {
                    fmu.get_states(&mut self.x).map_err(Failure::text)?;
                }
                return Ok(());
            }
        }
        Err(format!(
            "the plant's event iteration at t = {t} did not end in {MAX_ITERATIONS} iterations"
        ))
    }

    /// Integrates from `t` to `t + h` with the inputs as set, stopping at time events; the
    /// instance ends at `t + h` with its states there (its outputs are those of t + h).
    pub fn step(&mut self, fmu: &mut dyn Calls, t: f64, h: f64) -> Result<(), String> {
        let end = t + h;
        // Intervals shorter than this are not integrated (the integrator cannot resolve them).
        let resolution = 64.0 * f64::EPSILON * end.abs().max(h);
        let mut now = t;
        loop {
            let target = match self.next_event {
                Some(te) if te < end - resolution => te.max(now),
                _ => end,
            };
            match self.stepper.as_mut() {
                Some(stepper) => {
                    if target - now > resolution {
                        stepper.integrate(fmu, now, &mut self.x, target, &self.tolerance)?;
                    }
                    fmu.set_time(target).map_err(Failure::text)?;
                    fmu.set_states(&self.x).map_err(Failure::text)?;
                }
                None => fmu.set_time(target).map_err(Failure::text)?,
            }
            let (enter, terminate) = fmu.completed_step().map_err(Failure::text)?;
            if terminate {
                return Err(format!(
                    "the plant asked to terminate the simulation at t = {target}"
                ));
            }
            now = target;
            let timed = self.next_event.is_some_and(|te| te <= now + resolution);
            if enter || timed {
                fmu.enter_event_mode().map_err(Failure::text)?;
                self.event_iteration(fmu, now)?;
                if let Some(te) = self.next_event.filter(|te| timed && *te <= now) {
                    return Err(format!(
                        "the plant's next time event ({te}) is not after the one it just \
                         handled at t = {now}"
                    ));
                }
            }
            if now >= end {
                return Ok(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = 1 with a time event every 2.5 ms that resets x to 0, and an enterEventMode asked for
    /// once, at the first completed step after t = 3.5 ms (4 ms).
    #[derive(Default)]
    struct Sawtooth {
        t: f64,
        x: f64,
        events: Vec<f64>,
        asked: bool,
        calls: Vec<&'static str>,
    }

    impl Calls for Sawtooth {
        fn set_time(&mut self, t: f64) -> Result<(), Failure> {
            self.t = t;
            Ok(())
        }
        fn set_states(&mut self, x: &[f64]) -> Result<(), Failure> {
            self.x = x[0];
            Ok(())
        }
        fn get_states(&mut self, x: &mut [f64]) -> Result<(), Failure> {
            x[0] = self.x;
            Ok(())
        }
        fn derivatives(&mut self, dx: &mut [f64]) -> Result<(), Failure> {
            dx[0] = 1.0;
            Ok(())
        }
        fn completed_step(&mut self) -> Result<(bool, bool), Failure> {
            self.calls.push("completed");
            let ask = self.t > 3.5e-3 && !self.asked;
            self.asked |= ask;
            Ok((ask, false))
        }
        fn enter_event_mode(&mut self) -> Result<(), Failure> {
            self.calls.push("event");
            Ok(())
        }
        fn update_discrete_states(&mut self, flags: &mut EventFlags) -> Result<(), Failure> {
            let period = 2.5e-3;
            let due = (self.t / period).round() * period;
            let reset = self.t > 0.0 && (self.t - due).abs() < 1e-12;
            if reset {
                self.events.push(self.t);
                self.x = 0.0;
            }
            flags.values_of_continuous_states_changed = reset;
            flags.next_event_time = Some((self.t / period + 1e-9).floor() * period + period);
            Ok(())
        }
        fn enter_continuous_time_mode(&mut self) -> Result<(), Failure> {
            Ok(())
        }
    }

    #[test]
    fn time_events_stop_the_integration_and_reset_the_state() {
        let mut fmu = Sawtooth::default();
        let mut run = Run::start(&mut fmu, 1, 1e-9).unwrap();
        assert_eq!(run.next_event, Some(2.5e-3));
        let h = 1e-3;
        for k in 0..6 {
            run.step(&mut fmu, k as f64 * h, h).unwrap();
        }
        assert_eq!(fmu.events.len(), 2, "{:?}", fmu.events);
        assert!((fmu.events[0] - 2.5e-3).abs() < 1e-15);
        assert!((fmu.events[1] - 5e-3).abs() < 1e-15);
        // x grows from the last reset at 5 ms to 6 ms.
        assert!((run.x[0] - 1e-3).abs() < 1e-12, "{}", run.x[0]);
        assert!((fmu.t - 6e-3).abs() < 1e-15);
        // Six intervals, the one over 2.5 ms cut in two (the event at 5 ms is a point's); Event
        // Mode at 2.5 and 5 ms for the time events and at 4 ms where the plant asked for it.
        let completed = fmu.calls.iter().filter(|c| **c == "completed").count();
        let entered = fmu.calls.iter().filter(|c| **c == "event").count();
        assert_eq!(completed, 7);
        assert_eq!(entered, 3);
    }
}
