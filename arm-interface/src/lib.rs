//! The part of the FMUs' interface both share. The physical parameters that ArmPlant and
//! SdreController's nominal model share (docs/interface.md; defaults from docs/model.md §4) are
//! listed once, in `arm_model::physical_parameters!`; from that list this crate makes their
//! variables, [`arm_variables!`] appends them to an FMU's variable table, and [`plant_params`]
//! reads them back as `arm_model` parameters.

pub use arm_model;
pub use fmi_layer;

use arm_model::params::{ArmParams, MotorParams, PlantParams, Rule};
use fmi_layer::{Causality, DefaultExperiment, Initial, Start, Values, Var, VarDef, Variability};

/// Both FMUs' default experiment: the thesis's 3 s runs at the 1 ms communication step.
pub const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
    start_time: 0.0,
    stop_time: 3.0,
    step_size: 1e-3,
};

pub const AUTHOR: &str = "arm-fmu project";

/// The `fmi_layer::ModelInfo` of one of this project's FMUs: the identifier is also its name;
/// the GUID and the FMI 3.0 instantiation token are derived from the variable table and the
/// state version (a serialized state names the GUID it was made by, and another GUID is
/// refused); the version is the invoking crate's.
#[macro_export]
macro_rules! model_info {
    ($identifier:expr, $table:expr, $state_version:expr, $description:expr, $documentation:expr) => {
        $crate::fmi_layer::ModelInfo {
            model_name: $identifier,
            model_identifier: $identifier,
            guid: $crate::fmi_layer::guid!($identifier, $table, $state_version),
            instantiation_token: $crate::fmi_layer::instantiation_token!(
                $identifier,
                $table,
                $state_version
            ),
            state_version: $state_version,
            description: $description,
            version: env!("CARGO_PKG_VERSION"),
            author: $crate::AUTHOR,
            default_experiment: $crate::DEFAULT_EXPERIMENT,
            documentation: $documentation,
            variables: $table,
        }
    };
}

/// A fixed parameter with an exact start value.
pub const PARAMETER: VarDef = VarDef {
    causality: Causality::Parameter,
    variability: Variability::Fixed,
    initial: Some(Initial::Exact),
    ..VarDef::DEFAULT
};

/// A computed output.
pub const OUTPUT: VarDef = VarDef {
    causality: Causality::Output,
    variability: Variability::Continuous,
    initial: Some(Initial::Calculated),
    ..VarDef::DEFAULT
};

/// A continuous input starting at 0.
pub const INPUT: VarDef = VarDef {
    causality: Causality::Input,
    variability: Variability::Continuous,
    start: Start::Real(0.0),
    ..VarDef::DEFAULT
};

/// A physical parameter's variable: min and max from its rule.
const fn physical(
    name: &'static str,
    description: &'static str,
    unit: Option<&'static str>,
    start: f64,
    rule: Rule,
    source: &'static str,
) -> VarDef {
    let (min, max) = rule.bounds();
    VarDef {
        name,
        description,
        unit,
        start: Start::Real(start),
        min,
        max,
        source,
        ..PARAMETER
    }
}

/// Reads a parameter field from an FMU's values.
trait Read {
    fn read(v: &Values, var: Var) -> Self;
}

impl Read for f64 {
    fn read(v: &Values, var: Var) -> Self {
        v.real(var)
    }
}

impl Read for [f64; 3] {
    fn read(v: &Values, var: Var) -> Self {
        v.array(var)
    }
}

/// The physical parameters' variables, their handles in a table and their reading, from the list
/// of `arm_model::physical_parameters!`.
macro_rules! physical_interface {
    (
        {}
        arm { $( $af:ident : $aty:ty => $ah:ident $an:literal, $au:expr, $ad:expr, $ar:ident,
                 $asrc:literal, $adesc:literal; )* }
        motor { $( $mf:ident : $mty:ty => $mh:ident $mn:literal, $mu:expr, $md:expr, $mr:ident,
                   $msrc:literal, $mdesc:literal; )* }
    ) => {
        $( pub const $ah: VarDef = physical($an, $adesc, $au, $ad, Rule::$ar, $asrc); )*
        $( pub const $mh: VarDef = physical($mn, $mdesc, $mu, $md, Rule::$mr, $msrc); )*

        /// Where an FMU's table put the physical parameters.
        pub struct PhysicalVars {
            $( pub $af: Var, )*
            $( pub $mf: Var, )*
        }

        /// The parameters as set, unvalidated (the three motors alike).
        pub fn plant_params(v: &Values, p: &PhysicalVars) -> PlantParams {
            let motor = MotorParams { $( $mf: Read::read(v, p.$mf), )* };
            PlantParams {
                arm: ArmParams { $( $af: Read::read(v, p.$af), )* },
                motors: [motor; 3],
            }
        }
    };
}

arm_model::physical_parameters!(physical_interface {});

/// Declares an FMU's variable table (see `fmi_layer::variables!`) with the physical
/// parameters appended, and `PHYSICAL`, their handles.
#[macro_export]
macro_rules! arm_variables {
    ($($entries:tt)*) => {
        $crate::arm_model::physical_parameters!($crate::__arm_variables { $($entries)* });
    };
}

/// `arm_variables!`'s callback (internal).
#[doc(hidden)]
#[macro_export]
macro_rules! __arm_variables {
    (
        { $($entries:tt)* }
        arm { $( $af:ident : $aty:ty => $ah:ident $an:literal, $au:expr, $ad:expr, $ar:ident,
                 $asrc:literal, $adesc:literal; )* }
        motor { $( $mf:ident : $mty:ty => $mh:ident $mn:literal, $mu:expr, $md:expr, $mr:ident,
                   $msrc:literal, $mdesc:literal; )* }
    ) => {
        $crate::fmi_layer::variables! {
            $($entries)*
            $( $ah: Real[<$aty as $crate::arm_model::params::Field>::LEN] as $crate::$ah {} )*
            $( $mh: Real[<$mty as $crate::arm_model::params::Field>::LEN] as $crate::$mh {} )*
        }
        /// Handles of the physical parameters in this table.
        pub const PHYSICAL: $crate::PhysicalVars = $crate::PhysicalVars {
            $( $af: $ah, )*
            $( $mf: $mh, )*
        };
    };
}
