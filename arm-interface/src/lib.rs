//! The part of the FMUs' interface both share. The physical parameters that ArmPlant and
//! SdreController's nominal model share (docs/interface.md; defaults from docs/model.md §4) are
//! listed once, in `arm_model::physical_parameters!`; from that list this crate makes their
//! variables, [`arm_variables!`] appends them to an FMU's variable table, and [`plant_params`]
//! reads them back as `arm_model` parameters.

pub use arm_model;
pub use fmi_layer;

use arm_model::params::{ArmParams, ChainParams, MotorParams, PlantParams, Rule, Structure};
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

/// A chain parameter's variable: start values element by element (docs/model.md §2.1), no bounds
/// (the chain's validation says what is not physical, and why).
const fn chain_parameter(
    name: &'static str,
    description: &'static str,
    unit: Option<&'static str>,
    start: Start,
    source: &'static str,
) -> VarDef {
    VarDef {
        name,
        description,
        unit,
        start,
        source,
        ..PARAMETER
    }
}

/// Which description of the arm both FMUs use (docs/interface.md).
pub const STRUCTURE: VarDef = VarDef {
    name: "structure",
    description: "The arm's description: 0 = the thesis's planar arm (m, l, cm, I, mu, g), 1 = a serial chain of three revolute joints as a URDF gives it (joint*_xyz, joint*_rpy, joint*_axis, link*_mass, link*_com, link*_rpy, link*_inertia, gravity, damping, tip_xyz); the other description's parameters must stay at their defaults",
    start: Start::Integer(0),
    min: Some(0.0),
    max: Some(1.0),
    source: "docs/model.md 2.1",
    ..PARAMETER
};

/// Reads a parameter field from an FMU's values.
trait Read {
    fn read(v: &Values, var: Var) -> Self;
}

impl Read for f64 {
    fn read(v: &Values, var: Var) -> Self {
        v.real(var)
    }
}

impl<const N: usize> Read for [f64; N] {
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
        chain { $( $cf:ident : $cty:ty => $ch:ident $cn:literal, $cu:expr, $cd:tt,
                   $csrc:literal, $cdesc:literal; )* }
    ) => {
        $( pub const $ah: VarDef = physical($an, $adesc, $au, $ad, Rule::$ar, $asrc); )*
        $( pub const $mh: VarDef = physical($mn, $mdesc, $mu, $md, Rule::$mr, $msrc); )*
        $( pub const $ch: VarDef = chain_parameter($cn, $cdesc, $cu, $crate::chain_start!($cd), $csrc); )*

        /// Where an FMU's table put the physical parameters.
        pub struct PhysicalVars {
            pub structure: Var,
            $( pub $af: Var, )*
            $( pub $mf: Var, )*
            $( pub $cf: Var, )*
        }

        /// The parameters as set, unvalidated: each motor's constants from its element of the
        /// motor variables (one per joint).
        pub fn plant_params(v: &Values, p: &PhysicalVars) -> PlantParams {
            $( let $mf: [f64; 3] = Read::read(v, p.$mf); )*
            PlantParams {
                structure: match v.integer(p.structure) {
                    0 => Structure::Planar,
                    _ => Structure::Chain,
                },
                arm: ArmParams { $( $af: Read::read(v, p.$af), )* },
                chain: ChainParams { $( $cf: Read::read(v, p.$cf), )* },
                motors: std::array::from_fn(|k| MotorParams { $( $mf: $mf[k], )* }),
            }
        }
    };
}

/// A chain parameter's default as its variable's start: one value, or one per element.
#[doc(hidden)]
#[macro_export]
macro_rules! chain_start {
    ([$($x:expr),*]) => {
        Start::Reals(&[$($x),*])
    };
    ($x:literal) => {
        Start::Real($x)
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
        chain { $( $cf:ident : $cty:ty => $ch:ident $cn:literal, $cu:expr, $cd:tt,
                   $csrc:literal, $cdesc:literal; )* }
    ) => {
        $crate::fmi_layer::variables! {
            $($entries)*
            STRUCTURE: Integer[1] as $crate::STRUCTURE {}
            $( $ah: Real[<$aty as $crate::arm_model::params::Field>::LEN] as $crate::$ah {} )*
            $( $mh: Real[3] as $crate::$mh {} )*
            $( $ch: Real[<$cty as $crate::arm_model::params::Field>::LEN] as $crate::$ch {} )*
        }
        /// Handles of the physical parameters in this table.
        pub const PHYSICAL: $crate::PhysicalVars = $crate::PhysicalVars {
            structure: STRUCTURE,
            $( $af: $ah, )*
            $( $mf: $mh, )*
            $( $cf: $ch, )*
        };
    };
}
