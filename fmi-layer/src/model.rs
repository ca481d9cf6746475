//! What a model provides to the generic layer: a description and four operations.

use crate::variables::{Values, Var, VarDef};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Static facts about an FMU, written into modelDescription.xml and the documentation.
pub struct ModelInfo {
    pub model_name: &'static str,
    /// Also the name of the shared object in `binaries/linux64/`.
    pub model_identifier: &'static str,
    /// The instantiation token, checked by fmi2Instantiate; the XML is written from it too.
    /// Derived with `fmi_layer::guid!(model_identifier, variables, state_version)`, which
    /// the `pin_interface!` tests check.
    pub guid: &'static str,
    /// The FMI 3.0 edition's instantiation token, derived with
    /// `fmi_layer::instantiation_token!(model_identifier, variables, state_version)`.
    pub instantiation_token: &'static str,
    /// The version of the layout of the model's FMU state: raise it whenever the serialized
    /// state changes (a field added, removed or retyped), so that the GUID changes with it.
    pub state_version: u32,
    pub description: &'static str,
    pub version: &'static str,
    pub author: &'static str,
    pub default_experiment: DefaultExperiment,
    /// The body of documentation/index.html before the generated variable table (HTML).
    pub documentation: &'static str,
    pub variables: &'static [VarDef],
}

pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
}

/// What fmi2SetupExperiment told the FMU.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Experiment {
    pub start_time: f64,
    pub tolerance: Option<f64>,
    pub stop_time: Option<f64>,
}

/// How a step ended, when it did not succeed.
#[derive(Clone, Debug, PartialEq)]
pub enum StepFailure {
    /// Only part of the step was computed: the state is valid at `reached` (fmi2Discard).
    Discard { reached: f64, message: String },
    /// The model cannot go on (fmi2Error).
    Error(String),
}

/// An FMU model. The generic layer owns the variable values and calls these operations at the
/// points of the FMI 2.0 state machine; it handles every check of state, arguments and
/// causality itself. The model is stored in FMU states, so its fields must be explicit data.
pub trait Model: Clone + Serialize + DeserializeOwned + 'static {
    const INFO: ModelInfo;

    /// Builds the model from the parameters and start values (refusing non-physical ones with
    /// a message that names the parameter) and writes the initial outputs. Called on every
    /// fmi2GetXXX in Initialization Mode after a change and at fmi2ExitInitializationMode, so
    /// it must be deterministic.
    fn initialize(values: &mut Values, experiment: &Experiment) -> Result<Self, String>;

    /// Brings the outputs up to date with the current state and inputs: called before the
    /// first read after inputs were set or a step was taken, and before a step. Must be
    /// idempotent (it may run more than once at one communication point).
    fn update_outputs(&mut self, values: &mut Values);

    /// Whether output `var` already holds what `update_outputs` would write, although inputs
    /// were set or a step was taken since: an output that at this point does not depend on the
    /// point's inputs (a command made one step ahead). A read of such outputs alone leaves the
    /// update to the next read of another output or to the step, so a master that reads the
    /// outputs before it sets the inputs (Jacobi) costs one update a step, not two. Default:
    /// none.
    fn output_is_current(&self, _var: Var) -> bool {
        false
    }

    /// Whether `do_step` relies on `update_outputs` having seen the inputs set since the last
    /// read, as a controller that computes its command there does. A model that reads its
    /// inputs from the values itself says false, and its outputs are then brought up to date
    /// only when they are read (not also before every step).
    const STEP_NEEDS_FRESH_OUTPUTS: bool = true;

    /// Advances from `t` to `t + h` with the inputs held. Outputs are refreshed afterwards by
    /// `update_outputs`.
    fn do_step(&mut self, values: &mut Values, t: f64, h: f64) -> Result<(), StepFailure>;

    /// A message for the log (category logEvents) that the last successful step raised, taken
    /// once: for example a communication step that differs from what the model assumed.
    fn take_event(&mut self) -> Option<String> {
        None
    }

    /// Model Exchange: the number of continuous states (0: Co-Simulation only). Their order is
    /// the order of the table's variables that declare `derivative_of`.
    const CONTINUOUS_STATES: usize = 0;

    /// Model Exchange: the continuous states.
    fn continuous_states(&self, _x: &mut [f64]) {}

    /// Model Exchange: sets the continuous states (all finite, checked by the layer).
    fn set_continuous_states(&mut self, _x: &[f64]) {}

    /// Model Exchange: the state derivatives at the current states and inputs.
    fn derivatives(&self, _values: &Values, _dx: &mut [f64]) {}

    /// A sampled model: the parameter that holds its sample period. The FMI 3.0 edition then has
    /// an input Clock `sample_clock` (periodic, `intervalVariability="fixed"`, interval = this
    /// parameter, shift 0) and a Scheduled Execution interface. Under that clock (Scheduled
    /// Execution, or Co-Simulation with eventModeUsed) one activation at a tick t_k is
    /// `update_outputs` then `do_step(t_k, period)`, and the outputs are held until the next
    /// tick; without it (Co-Simulation without Event Mode, and FMI 2.0) each fmi3DoStep is a
    /// sample, as it always was.
    const SAMPLE_PERIOD: Option<Var> = None;

    /// Model Exchange: the number of event indicators (0: the model has no state events).
    const EVENT_INDICATORS: usize = 0;

    /// Model Exchange: the event indicators at the current states and inputs.
    fn event_indicators(&self, _values: &Values, _z: &mut [f64]) {}
}
