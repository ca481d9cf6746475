//! The coupling that `arm-master` runs, as a library: FMUs loaded by path on the rust-fmi
//! importer, parameters set by name, docs/interface.md's exchange at a communication point, and rows
//! of outputs read for recording. `arm-master` (src/main.rs) adds the options, recording and
//! output files; the in-process closed-loop benchmark (benches/closed_loop.rs) drives the same
//! loop.
//!
//! The plant may be of another make: Model Exchange only (src/me.rs integrates it between the
//! communication points), and with its own names and units (src/plant.rs binds them to the
//! coupling's).

pub mod coupling;
pub mod import;
pub mod me;
pub mod plant;
pub mod table;

pub use coupling::*;
pub use import::*;
