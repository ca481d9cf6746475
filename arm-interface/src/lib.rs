//! The physical parameters that ArmPlant and SdreController's nominal model share, with the
//! same names and defaults (docs/interface.md; defaults from docs/model.md §4). They are defined once
//! here: [`arm_variables!`] declares an FMU's variable table with these entries appended, and
//! [`plant_params`] reads them back as `arm_model` parameters.

pub use fmi2_export;

use arm_model::params::{ArmParams, MotorParams, PlantParams};
use fmi2_export::{Causality, DefaultExperiment, Initial, Start, Values, Var, VarDef, Variability};

/// Both FMUs' default experiment: the thesis's 3 s runs at the 1 ms communication step.
pub const DEFAULT_EXPERIMENT: DefaultExperiment = DefaultExperiment {
    start_time: 0.0,
    stop_time: 3.0,
    step_size: 1e-3,
};

pub const AUTHOR: &str = "arm-fmu project";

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

const fn physical(
    name: &'static str,
    description: &'static str,
    unit: Option<&'static str>,
    start: f64,
    source: &'static str,
) -> VarDef {
    VarDef {
        name,
        description,
        unit,
        start: Start::Real(start),
        min: Some(0.0),
        source,
        ..PARAMETER
    }
}

pub const M: VarDef = physical("m", "Mass of link {k}", Some("kg"), 0.275, "thesis Table 3");
pub const L: VarDef = physical(
    "l",
    "Length of link {k}",
    Some("m"),
    0.157,
    "thesis Table 3 (printed cm; metres meant)",
);
pub const CM: VarDef = VarDef {
    max: Some(1.0),
    ..physical(
        "cm",
        "Centre of mass of link {k} as a fraction of its length, in (0, 1]",
        None,
        0.5,
        "not printed; uniform link",
    )
};
pub const I: VarDef = physical(
    "I",
    "Centroidal moment of inertia of link {k}",
    Some("kg.m2"),
    5.6487e-4,
    "m l^2/12, uniform rod (not printed)",
);
pub const MU: VarDef = physical(
    "mu",
    "Dissipation constant of joint {k} (Rayleigh function on the absolute link speeds)",
    Some("N.m.s/rad"),
    0.15,
    "thesis Table 3",
);
pub const G: VarDef = physical(
    "g",
    "Gravitational acceleration (along -y)",
    Some("m/s2"),
    9.81,
    "standard gravity",
);
pub const B_V: VarDef = physical(
    "b_v",
    "Rotor viscous friction",
    Some("N.m.s"),
    7.6e-7,
    "thesis Table 1 (Pittman GM9413-3)",
);
pub const J_M: VarDef = physical(
    "J_m",
    "Rotor inertia",
    Some("kg.m2"),
    2.8e-6,
    "thesis Table 1",
);
pub const K_M: VarDef = physical(
    "K_m",
    "Motor torque constant",
    Some("N.m/A"),
    3.95e-2,
    "thesis Table 1",
);
pub const K_G: VarDef = physical(
    "K_g",
    "Motor back-EMF constant",
    Some("V.s/rad"),
    3.95e-2,
    "thesis Table 1",
);
pub const R_A: VarDef = physical(
    "R_a",
    "Armature resistance",
    Some("Ohm"),
    8.33,
    "thesis Table 1",
);
pub const L_A: VarDef = physical(
    "L_a",
    "Armature inductance",
    Some("H"),
    6.17e-3,
    "thesis Table 1",
);
pub const N_GEAR: VarDef = physical(
    "N_gear",
    "Gear ratio N",
    None,
    40.0,
    "docs/model.md 3: tau_p/(K_m i_ap) = 40.4, rounded",
);
pub const V_MAX: VarDef = physical(
    "V_max",
    "Supply voltage limit",
    Some("V"),
    12.0,
    "thesis Table 1",
);
pub const I_PEAK: VarDef = physical(
    "i_peak",
    "Peak armature current (data sheet; for reference)",
    Some("A"),
    1.44,
    "thesis Table 1",
);
pub const TAU_PEAK: VarDef = physical(
    "tau_peak",
    "Peak output torque (data sheet; for reference)",
    Some("N.m"),
    2.3,
    "thesis Table 1",
);

/// Where an FMU's table put the physical parameters.
pub struct PhysicalVars {
    pub m: Var,
    pub l: Var,
    pub cm: Var,
    pub inertia: Var,
    pub mu: Var,
    pub g: Var,
    pub b_v: Var,
    pub j_m: Var,
    pub k_m: Var,
    pub k_g: Var,
    pub r_a: Var,
    pub l_a: Var,
    pub n_gear: Var,
    pub v_max: Var,
    pub i_peak: Var,
    pub tau_peak: Var,
}

/// The parameters as set, unvalidated (the three motors alike).
pub fn plant_params(v: &Values, p: &PhysicalVars) -> PlantParams {
    let motor = MotorParams {
        b_v: v.real(p.b_v),
        j_m: v.real(p.j_m),
        k_m: v.real(p.k_m),
        k_g: v.real(p.k_g),
        r_a: v.real(p.r_a),
        l_a: v.real(p.l_a),
        n_gear: v.real(p.n_gear),
        v_max: v.real(p.v_max),
        i_peak: v.real(p.i_peak),
        tau_peak: v.real(p.tau_peak),
    };
    PlantParams {
        arm: ArmParams {
            m: v.array(p.m),
            l: v.array(p.l),
            cm: v.array(p.cm),
            inertia: v.array(p.inertia),
            mu: v.array(p.mu),
            g: v.real(p.g),
        },
        motors: [motor; 3],
    }
}

/// Declares an FMU's variable table (see `fmi2_export::variables!`) with the physical
/// parameters appended, and `PHYSICAL`, their handles.
#[macro_export]
macro_rules! arm_variables {
    ($($entries:tt)*) => {
        $crate::fmi2_export::variables! {
            $($entries)*
            M: Real[3] as PM {}
            L: Real[3] as PL {}
            CM: Real[3] as PCM {}
            I: Real[3] as PI_ {}
            MU: Real[3] as PMU {}
            G: Real[1] as PG {}
            B_V: Real[1] as PB_V {}
            J_M: Real[1] as PJ_M {}
            K_M: Real[1] as PK_M {}
            K_G: Real[1] as PK_G {}
            R_A: Real[1] as PR_A {}
            L_A: Real[1] as PL_A {}
            N_GEAR: Real[1] as PN_GEAR {}
            V_MAX: Real[1] as PV_MAX {}
            I_PEAK: Real[1] as PI_PEAK {}
            TAU_PEAK: Real[1] as PTAU_PEAK {}
        }
        use $crate::{
            B_V as PB_V, CM as PCM, G as PG, I as PI_, I_PEAK as PI_PEAK, J_M as PJ_M, K_G as PK_G,
            K_M as PK_M, L as PL, L_A as PL_A, M as PM, MU as PMU, N_GEAR as PN_GEAR, R_A as PR_A,
            TAU_PEAK as PTAU_PEAK, V_MAX as PV_MAX,
        };
        /// Handles of the physical parameters in this table.
        pub const PHYSICAL: $crate::PhysicalVars = $crate::PhysicalVars {
            m: M, l: L, cm: CM, inertia: I, mu: MU, g: G, b_v: B_V, j_m: J_M, k_m: K_M, k_g: K_G,
            r_a: R_A, l_a: L_A, n_gear: N_GEAR, v_max: V_MAX, i_peak: I_PEAK, tau_peak: TAU_PEAK,
        };
    };
}
