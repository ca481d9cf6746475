//! The two states no physical FMU input reaches: Error (a model failure in a step) and Fatal (a
//! panic inside the FMU). A small model that fails on request drives the generic layer's C
//! functions into both and checks each function there against FMI 2.0 §4.2.4.

use fmi_layer::fmi2::api;
use fmi_layer::fmi2::ffi::*;
use fmi_layer::instance::{Instance, Interface};
use fmi_layer::logger::Logger;
use fmi_layer::{
    Causality, Experiment, Initial, Model, ModelInfo, Start, StepFailure, Values, Variability,
};
use serde::{Deserialize, Serialize};
use std::ptr;

mod vars {
    use super::*;
    fmi_layer::variables! {
        U: Real[1] { name: "u", description: "1 fails the next step with fmi2Error, 2 panics", causality: Causality::Input, variability: Variability::Continuous, start: Start::Real(0.0) }
        Y: Real[1] { name: "y", description: "The input, echoed", causality: Causality::Output, variability: Variability::Continuous, initial: Some(Initial::Calculated) }
    }
}

#[derive(Clone, Serialize, Deserialize)]
struct Failing;

impl Model for Failing {
    const INFO: ModelInfo =
        fmi_layer::testing::test_model_info("Failing", "{failing}", "{failing-fmi3}", vars::TABLE);

    fn initialize(v: &mut Values, _: &Experiment) -> Result<Self, String> {
        v.set_real(vars::Y, v.real(vars::U));
        Ok(Failing)
    }

    fn update_outputs(&mut self, v: &mut Values) {
        v.set_real(vars::Y, v.real(vars::U));
    }

    fn do_step(&mut self, v: &mut Values, _t: f64, _h: f64) -> Result<(), StepFailure> {
        match v.real(vars::U) as i32 {
            1 => Err(StepFailure::Error("the model failed".into())),
            2 => panic!("a bug inside the model"),
            _ => Ok(()),
        }
    }
}

const OK: i32 = 0;
const ERROR: i32 = 3;
const FATAL: i32 = 4;

/// An initialized instance whose next step fails as `how` says (1: fmi2Error, 2: panic).
unsafe fn failing_instance(how: f64) -> fmi2Component {
    let logger = Logger::new(None, ptr::null_mut(), "test", false);
    let inst = Box::new(Instance::<Failing>::new(
        logger,
        None,
        Interface::CoSimulation,
    ));
    let c = Box::into_raw(inst) as fmi2Component;
    assert_eq!(api::setup_experiment::<Failing>(c, 0, 0.0, 0.0, 0, 0.0), OK);
    assert_eq!(api::enter_initialization_mode::<Failing>(c), OK);
    assert_eq!(api::exit_initialization_mode::<Failing>(c), OK);
    let vr = vars::U.vr;
    assert_eq!(api::set_real::<Failing>(c, &vr, 1, &how), OK);
    c
}

/// Every function once, with valid arguments, in the instance's current state; returns the
/// statuses by name. Uses fresh instances so the calls do not influence each other.
unsafe fn statuses(how: f64, expected_step: i32) -> Vec<(&'static str, i32)> {
    let mut out = Vec::new();
    let mut check = |name: &'static str, f: &dyn Fn(fmi2Component) -> i32| {
        let c = failing_instance(how);
        assert_eq!(api::do_step::<Failing>(c, 0.0, 0.1, 1), expected_step);
        out.push((name, f(c)));
        api::free_instance::<Failing>(c);
    };
    let vr = vars::Y.vr;
    check("fmi2GetReal", &|c| {
        api::get_real::<Failing>(c, &vr, 1, &mut 0.0)
    });
    check("fmi2SetReal", &|c| {
        api::set_real::<Failing>(c, &vars::U.vr, 1, &0.0)
    });
    check("fmi2DoStep", &|c| api::do_step::<Failing>(c, 0.0, 0.1, 1));
    check("fmi2Terminate", &|c| api::terminate::<Failing>(c));
    check("fmi2Reset", &|c| api::reset::<Failing>(c));
    check("fmi2SetDebugLogging", &|c| {
        api::set_debug_logging::<Failing>(c, 1, 0, ptr::null())
    });
    check("fmi2GetFMUstate", &|c| {
        let mut s: fmi2FMUstate = ptr::null_mut();
        let status = api::get_fmu_state::<Failing>(c, &mut s);
        if status == OK {
            api::free_fmu_state::<Failing>(c, &mut s);
        }
        status
    });
    check("fmi2GetRealStatus", &|c| {
        api::get_real_status::<Failing>(c, fmi2LastSuccessfulTime, &mut 0.0)
    });
    check("fmi2SetupExperiment", &|c| {
        api::setup_experiment::<Failing>(c, 0, 0.0, 0.0, 0, 0.0)
    });
    out
}

#[test]
fn the_error_state_allows_only_what_fmi2_allows() {
    // FMI 2.0 §4.2.4, state "error": Get*, FMU state functions, SetDebugLogging, Reset and
    // FreeInstance are allowed; stepping, setting, terminating and status queries are not.
    let expected = [
        ("fmi2GetReal", OK),
        ("fmi2SetReal", ERROR),
        ("fmi2DoStep", ERROR),
        ("fmi2Terminate", ERROR),
        ("fmi2Reset", OK),
        ("fmi2SetDebugLogging", OK),
        ("fmi2GetFMUstate", OK),
        ("fmi2GetRealStatus", ERROR),
        ("fmi2SetupExperiment", ERROR),
    ];
    assert_eq!(unsafe { statuses(1.0, ERROR) }, expected);
}

#[test]
fn a_panic_becomes_fatal_and_only_free_instance_remains() {
    let got = unsafe { statuses(2.0, FATAL) };
    assert!(got.iter().all(|(_, s)| *s == FATAL), "{got:?}");
    // A rollback from a state taken before the failure revives an instance in Error, not Fatal.
    unsafe {
        let c = failing_instance(1.0);
        let mut s: fmi2FMUstate = ptr::null_mut();
        assert_eq!(api::get_fmu_state::<Failing>(c, &mut s), OK);
        assert_eq!(api::do_step::<Failing>(c, 0.0, 0.1, 1), ERROR);
        assert_eq!(api::set_fmu_state::<Failing>(c, s), OK);
        assert_eq!(api::set_real::<Failing>(c, &vars::U.vr, 1, &0.0), OK);
        assert_eq!(api::do_step::<Failing>(c, 0.0, 0.1, 1), OK);
        assert_eq!(api::free_fmu_state::<Failing>(c, &mut s), OK);
        api::free_instance::<Failing>(c);
    }
}
