//! The control side of the project (docs/model.md §6–8, §10): continuous and discrete algebraic
//! Riccati solvers tuned for the slowly changing SDRE sequence, the state-dependent coefficient
//! (SDC) matrices of the arm and their sampled (zero-order-hold) discretization, the SDRE
//! tracking controller, the SDRE observer, the quintic reference, and the regulator that runs
//! them as one loop ([`regulator::Regulator`]).
//!
//! The nominal model is `arm-model`'s, the same code the ArmPlant FMU integrates.

pub mod controller;
pub mod current_limit;
pub mod disturbance;
pub mod gain_policy;
pub mod observer;
pub mod regulator;
pub mod riccati;
pub mod sampled;
pub mod sdc;
pub mod trajectory;
