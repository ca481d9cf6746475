//! Our generic FMI export layer, in the shape of the FMI Reference FMUs' `fmi2Functions.c` and
//! `fmi3Functions.c`: the whole C API of each standard is implemented once here, and an FMU is one
//! model type implementing [`Model`], one [`variables!`] table and one export macro per edition
//! ([`export_fmi2!`], [`export_fmi3!`]); one binary exports both editions' functions.
//!
//! The core, shared by both editions:
//! - [`model`]: what a model provides;
//! - [`instance`]: the state machine and the causality/variability rules;
//! - [`variables`]: the variable table, value references and storage;
//! - [`fmu_state`]: FMU states and their versioned serialization;
//! - [`logger`], [`resource`], [`units`], [`doc`], [`package`]: logging, the resource location,
//!   units, documentation and the `.fmu` archive.
//!
//! The front ends, [`fmi2`] and [`fmi3`]: each edition's C functions (over [`capi`]: the
//! checks, `catch_unwind` and logging) and its modelDescription.xml.

pub mod capi;
pub mod doc;
pub mod fmi2;
pub mod fmi3;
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

pub use model::{DefaultExperiment, Experiment, Model, ModelInfo, StepFailure};
pub use status::{Failure, FmiResult, Status};
pub use variables::{Causality, Dep, Initial, Kind, Start, Values, Var, VarDef, Variability};
