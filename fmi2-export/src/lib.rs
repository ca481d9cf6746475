//! A generic FMI 2.0 Co-Simulation export layer, in the shape of the FMI Reference FMUs'
//! `fmi2Functions.c`: the whole C API is implemented once here, and an FMU is one model type
//! implementing [`Model`], one [`variables!`] table and one [`export_fmi2!`] call.
//!
//! - [`api`]: the C functions (checks, `catch_unwind`, logging), generic over the model;
//! - [`instance`]: the state machine and the causality/variability rules;
//! - [`variables`]: the variable table, value references and storage;
//! - [`fmu_state`]: FMU states and their versioned serialization;
//! - [`xml`], [`doc`], [`package`]: modelDescription.xml, documentation and the `.fmu` archive.

pub mod api;
pub mod doc;
pub mod export;
pub mod ffi;
pub mod fmu_state;
pub mod instance;
pub mod logger;
pub mod model;
pub mod package;
pub mod resource;
pub mod status;
pub mod testing;
pub mod units;
pub mod variables;
pub mod xml;

pub use model::{DefaultExperiment, Experiment, Model, ModelInfo, StepFailure};
pub use status::{Failure, FmiResult, Status};
pub use variables::{Causality, Dep, Initial, Kind, Start, Values, Var, VarDef, Variability};
