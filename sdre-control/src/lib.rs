//! The control side of the project (MODEL.md §6–8): a continuous algebraic Riccati solver tuned
//! for the slowly changing SDRE sequence, the state-dependent coefficient (SDC) matrices of the
//! arm, the SDRE tracking controller, the SDRE observer and the quintic reference.
//!
//! The nominal model is `arm-model`'s, the same code the ArmPlant FMU integrates.

pub mod controller;
pub mod observer;
pub mod riccati;
pub mod sdc;
pub mod trajectory;
