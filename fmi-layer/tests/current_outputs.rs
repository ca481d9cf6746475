//! Outputs that do not depend on the point's inputs (`Model::output_is_current`): a master that
//! reads them before it sets the inputs (Jacobi) gets them without an update, so a step costs
//! one update, not two; any other output read still brings everything up to date.

use fmi_layer::instance::{Instance, Interface};
use fmi_layer::logger::Logger;
use fmi_layer::{
    Causality, Experiment, Initial, Kind, Model, ModelInfo, Start, StepFailure, Values, Var,
    Variability,
};
use serde::{Deserialize, Serialize};
use std::ptr;
use std::sync::atomic::{AtomicUsize, Ordering};

mod vars {
    use super::*;
    fmi_layer::variables! {
        U: Real[1] { name: "u", description: "The input", causality: Causality::Input, variability: Variability::Continuous, start: Start::Real(0.0) }
        HELD: Real[1] { name: "held", description: "The input of the point before, made at the step", causality: Causality::Output, variability: Variability::Continuous, initial: Some(Initial::Calculated) }
        ECHO: Real[1] { name: "echo", description: "The input", causality: Causality::Output, variability: Variability::Continuous, initial: Some(Initial::Calculated) }
    }
}

/// update_outputs calls, over the whole test binary's one test.
static UPDATES: AtomicUsize = AtomicUsize::new(0);

#[derive(Clone, Serialize, Deserialize)]
struct Delayed {
    stepped: bool,
}

impl Model for Delayed {
    const INFO: ModelInfo =
        fmi_layer::testing::test_model_info("Delayed", "{delayed}", "{delayed-fmi3}", vars::TABLE);

    fn initialize(v: &mut Values, _: &Experiment) -> Result<Self, String> {
        v.set_real(vars::HELD, v.real(vars::U));
        v.set_real(vars::ECHO, v.real(vars::U));
        Ok(Delayed { stepped: false })
    }

    fn update_outputs(&mut self, v: &mut Values) {
        UPDATES.fetch_add(1, Ordering::SeqCst);
        v.set_real(vars::ECHO, v.real(vars::U));
    }

    fn do_step(&mut self, v: &mut Values, _t: f64, _h: f64) -> Result<(), StepFailure> {
        v.set_real(vars::HELD, v.real(vars::U));
        self.stepped = true;
        Ok(())
    }

    fn output_is_current(&self, var: Var) -> bool {
        var == vars::HELD && self.stepped
    }
}

fn read(inst: &mut Instance<Delayed>, var: Var) -> f64 {
    let mut out = [f64::NAN];
    inst.get_values(Kind::Real, &[var.vr], &mut out).unwrap();
    out[0]
}

#[test]
fn a_current_output_read_before_the_inputs_costs_no_update() {
    let logger = Logger::new(None, ptr::null_mut(), "test", false);
    let mut inst = Instance::<Delayed>::new(logger, None, Interface::CoSimulation);
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization().unwrap();
    inst.exit_initialization().unwrap();
    let updates = || UPDATES.load(Ordering::SeqCst);
    let (h, mut t) = (0.1, 0.0);
    for k in 1..=3 {
        // Jacobi: the outputs read, then the inputs set, then the step.
        let before = updates();
        let held = read(&mut inst, vars::HELD);
        assert_eq!(
            updates(),
            before,
            "a current output is read without an update"
        );
        assert_eq!(held, if k == 1 { 0.0 } else { (k - 1) as f64 });
        inst.set_values(Kind::Real, &[vars::U.vr], &[k as f64])
            .unwrap();
        inst.do_step(t, h).unwrap();
        t += h;
        assert_eq!(updates(), before + 1, "one update a step: the step's own");
    }
    // Another output needs the update, and gets the inputs set since the step.
    let before = updates();
    inst.set_values(Kind::Real, &[vars::U.vr], &[7.0]).unwrap();
    assert_eq!(read(&mut inst, vars::ECHO), 7.0);
    assert_eq!(updates(), before + 1);
    assert_eq!(read(&mut inst, vars::HELD), 3.0);
    assert_eq!(updates(), before + 1, "up to date: no second update");
}
