//! Physics of the three-joint planar arm driven by three DC gearmotors.
//!
//! This crate is the single home of the equations in `docs/model.md` sections 1–5. The ArmPlant FMU
//! integrates them, and the SdreController FMU uses the same code as its nominal model. There is
//! no FMI in here.
//!
//! Conventions (docs/model.md §1): joint angles `theta` are relative, measured from the downward
//! vertical; absolute link angles are `phi = S theta` with `S` the lower-triangular matrix of
//! ones. Vectors are `nalgebra` statically sized types, so nothing here allocates.

pub mod arm;
pub mod armature;
pub mod chain;
pub mod kinematics;
pub mod motor;
pub mod noise;
pub mod ode;
pub mod params;
pub mod plant;
pub mod spd;
#[cfg(test)]
mod testing;
pub mod uncertainty;

pub use nalgebra::{Matrix3, SVector, Vector3};
