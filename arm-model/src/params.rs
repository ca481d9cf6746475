//! Physical parameters, their defaults (docs/model.md §4) and their validation.
//!
//! Parameter names in messages are the FMI variable names of docs/interface.md (`m[2]`, `R_a`, …), so
//! a user reading an error sees the name they set.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Link parameters of the arm (docs/model.md §1, §2), index k = joint/link k+1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    /// Link masses m_k [kg].
    pub m: [f64; 3],
    /// Link lengths l_k [m].
    pub l: [f64; 3],
    /// Centre-of-mass fractions cm_k: a_k = cm_k l_k, in (0, 1].
    pub cm: [f64; 3],
    /// Centroidal moments of inertia I_k [kg m²].
    pub inertia: [f64; 3],
    /// Joint dissipation constants μ_k [N m s/rad] (Rayleigh function, thesis 2.58).
    pub mu: [f64; 3],
    /// Gravitational acceleration g [m/s²], acting along −y.
    pub g: f64,
}

/// Constants of one Pittman GM9413-3 gearmotor (docs/model.md §3, thesis Table 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotorParams {
    /// Rotor viscous friction b_v [N m s].
    pub b_v: f64,
    /// Rotor inertia J_m [kg m²].
    pub j_m: f64,
    /// Torque constant K_m [N m/A].
    pub k_m: f64,
    /// Back-EMF constant K_g [V s/rad].
    pub k_g: f64,
    /// Armature resistance R_a [Ω].
    pub r_a: f64,
    /// Armature inductance L_a [H].
    pub l_a: f64,
    /// Gear ratio N.
    pub n_gear: f64,
    /// Supply voltage limit V_max [V].
    pub v_max: f64,
    /// Peak current i_ap [A] (data sheet; reported, not enforced by the plant).
    pub i_peak: f64,
    /// Peak output torque τ_p [N m] (data sheet; reported, not enforced by the plant).
    pub tau_peak: f64,
}

/// The physical parameters, listed once (docs/model.md §4): for each, its field in [`ArmParams`],
/// [`MotorParams`] (one motor's: the FMUs hold one value per joint) or [`ChainParams`] and the
/// field's type (per link, or one value), the handle and the FMI
/// variable name that arm-interface gives it (the name in error messages too), its unit,
/// default, rule, source and description. The macro hands the list, after the tokens in braces,
/// to the callback macro named first: this module makes the defaults and the validation from it,
/// arm-interface the FMUs' variables and their reading.
#[macro_export]
macro_rules! physical_parameters {
    ($($callback:tt)::+ { $($args:tt)* }) => {
        $($callback)::+ ! {
            { $($args)* }
            arm {
                m: [f64; 3] => M "m", Some("kg"), 0.275, Positive, "thesis Table 3",
                    "Mass of link {k}";
                l: [f64; 3] => L "l", Some("m"), 0.157, Positive,
                    "thesis Table 3 (printed cm; metres meant)", "Length of link {k}";
                cm: [f64; 3] => CM "cm", None, 0.5, Fraction, "not printed; uniform link",
                    "Centre of mass of link {k} as a fraction of its length, in (0, 1]";
                inertia: [f64; 3] => I "I", Some("kg.m2"), 5.6487e-4, Positive,
                    "m l^2/12, uniform rod (not printed)", "Centroidal moment of inertia of link {k}";
                mu: [f64; 3] => MU "mu", Some("N.m.s/rad"), 0.15, NonNegative, "thesis Table 3",
                    "Dissipation constant of joint {k} (Rayleigh function on the absolute link speeds)";
                g: f64 => G "g", Some("m/s2"), 9.81, NonNegative, "standard gravity",
                    "Gravitational acceleration (along -y)";
            }
            motor {
                b_v: f64 => B_V "b_v", Some("N.m.s"), 7.6e-7, NonNegative,
                    "thesis Table 1 (Pittman GM9413-3)", "Rotor viscous friction of motor {k}";
                j_m: f64 => J_M "J_m", Some("kg.m2"), 2.8e-6, Positive, "thesis Table 1",
                    "Rotor inertia of motor {k}";
                k_m: f64 => K_M "K_m", Some("N.m/A"), 3.95e-2, Positive, "thesis Table 1",
                    "Torque constant of motor {k}";
                k_g: f64 => K_G "K_g", Some("V.s/rad"), 3.95e-2, Positive, "thesis Table 1",
                    "Back-EMF constant of motor {k}";
                r_a: f64 => R_A "R_a", Some("Ohm"), 8.33, Positive, "thesis Table 1",
                    "Armature resistance of motor {k}";
                l_a: f64 => L_A "L_a", Some("H"), 6.17e-3, Positive, "thesis Table 1",
                    "Armature inductance of motor {k}";
                n_gear: f64 => N_GEAR "N_gear", None, 40.0, Positive,
                    "docs/model.md 3: tau_p/(K_m i_ap) = 40.4, rounded", "Gear ratio N of joint {k}";
                v_max: f64 => V_MAX "V_max", Some("V"), 12.0, Positive, "thesis Table 1",
                    "Supply voltage limit of motor {k}";
                i_peak: f64 => I_PEAK "i_peak", Some("A"), 1.44, Positive, "thesis Table 1",
                    "Peak armature current of motor {k} (data sheet; for reference)";
                tau_peak: f64 => TAU_PEAK "tau_peak", Some("N.m"), 2.3, Positive, "thesis Table 1",
                    "Peak output torque of joint {k}'s gearmotor (data sheet; for reference)";
            }
            chain {
                joint1_xyz: [f64; 3] => JOINT1_XYZ "joint1_xyz", Some("m"), [0.0, 0.0, 0.0],
                    "URDF joint origin xyz", "Joint 1 frame's origin in the base frame, coordinate {k} of (x, y, z)";
                joint1_rpy: [f64; 3] => JOINT1_RPY "joint1_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF joint origin rpy", "Joint 1 frame's orientation in the base frame, angle {k} of (roll, pitch, yaw)";
                joint1_axis: [f64; 3] => JOINT1_AXIS "joint1_axis", None, [0.0, -1.0, 0.0],
                    "URDF joint axis", "Joint 1's axis in its frame, component {k} (any nonzero vector)";
                joint2_xyz: [f64; 3] => JOINT2_XYZ "joint2_xyz", Some("m"), [0.0, 0.0, -0.157],
                    "URDF joint origin xyz", "Joint 2 frame's origin in link 1's frame, coordinate {k} of (x, y, z)";
                joint2_rpy: [f64; 3] => JOINT2_RPY "joint2_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF joint origin rpy", "Joint 2 frame's orientation in link 1's frame, angle {k} of (roll, pitch, yaw)";
                joint2_axis: [f64; 3] => JOINT2_AXIS "joint2_axis", None, [0.0, -1.0, 0.0],
                    "URDF joint axis", "Joint 2's axis in its frame, component {k} (any nonzero vector)";
                joint3_xyz: [f64; 3] => JOINT3_XYZ "joint3_xyz", Some("m"), [0.0, 0.0, -0.157],
                    "URDF joint origin xyz", "Joint 3 frame's origin in link 2's frame, coordinate {k} of (x, y, z)";
                joint3_rpy: [f64; 3] => JOINT3_RPY "joint3_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF joint origin rpy", "Joint 3 frame's orientation in link 2's frame, angle {k} of (roll, pitch, yaw)";
                joint3_axis: [f64; 3] => JOINT3_AXIS "joint3_axis", None, [0.0, -1.0, 0.0],
                    "URDF joint axis", "Joint 3's axis in its frame, component {k} (any nonzero vector)";
                link1_mass: f64 => LINK1_MASS "link1_mass", Some("kg"), 0.275,
                    "URDF inertial mass", "Mass of link 1";
                link1_com: [f64; 3] => LINK1_COM "link1_com", Some("m"), [0.0, 0.0, -0.0785],
                    "URDF inertial origin xyz", "Link 1's centre of mass in its frame, coordinate {k} of (x, y, z)";
                link1_rpy: [f64; 3] => LINK1_RPY "link1_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF inertial origin rpy", "Orientation of link 1's inertia frame in its frame, angle {k} of (roll, pitch, yaw)";
                link1_inertia: [f64; 6] => LINK1_INERTIA "link1_inertia", Some("kg.m2"),
                    [5.6487e-4, 0.0, 0.0, 5.6487e-4, 0.0, 0.0], "URDF inertia",
                    "Link 1's inertia tensor about its centre of mass, entry {k} of (ixx, ixy, ixz, iyy, iyz, izz)";
                link2_mass: f64 => LINK2_MASS "link2_mass", Some("kg"), 0.275,
                    "URDF inertial mass", "Mass of link 2";
                link2_com: [f64; 3] => LINK2_COM "link2_com", Some("m"), [0.0, 0.0, -0.0785],
                    "URDF inertial origin xyz", "Link 2's centre of mass in its frame, coordinate {k} of (x, y, z)";
                link2_rpy: [f64; 3] => LINK2_RPY "link2_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF inertial origin rpy", "Orientation of link 2's inertia frame in its frame, angle {k} of (roll, pitch, yaw)";
                link2_inertia: [f64; 6] => LINK2_INERTIA "link2_inertia", Some("kg.m2"),
                    [5.6487e-4, 0.0, 0.0, 5.6487e-4, 0.0, 0.0], "URDF inertia",
                    "Link 2's inertia tensor about its centre of mass, entry {k} of (ixx, ixy, ixz, iyy, iyz, izz)";
                link3_mass: f64 => LINK3_MASS "link3_mass", Some("kg"), 0.275,
                    "URDF inertial mass", "Mass of link 3";
                link3_com: [f64; 3] => LINK3_COM "link3_com", Some("m"), [0.0, 0.0, -0.0785],
                    "URDF inertial origin xyz", "Link 3's centre of mass in its frame, coordinate {k} of (x, y, z)";
                link3_rpy: [f64; 3] => LINK3_RPY "link3_rpy", Some("rad"), [0.0, 0.0, 0.0],
                    "URDF inertial origin rpy", "Orientation of link 3's inertia frame in its frame, angle {k} of (roll, pitch, yaw)";
                link3_inertia: [f64; 6] => LINK3_INERTIA "link3_inertia", Some("kg.m2"),
                    [5.6487e-4, 0.0, 0.0, 5.6487e-4, 0.0, 0.0], "URDF inertia",
                    "Link 3's inertia tensor about its centre of mass, entry {k} of (ixx, ixy, ixz, iyy, iyz, izz)";
                gravity: [f64; 3] => GRAVITY "gravity", Some("m/s2"), [0.0, 0.0, -9.81],
                    "URDF convention: z up", "Gravitational acceleration in the base frame, component {k}";
                damping: [f64; 6] => DAMPING "damping", Some("N.m.s/rad"),
                    [0.45, 0.3, 0.15, 0.3, 0.15, 0.15], "URDF joint damping on the diagonal; the default is the thesis's mu as S^T diag(mu) S",
                    "Joint damping matrix, entry {k} of (d11, d12, d13, d22, d23, d33): symmetric, positive semi-definite";
                tip_xyz: [f64; 3] => TIP_XYZ "tip_xyz", Some("m"), [0.0, 0.0, -0.157],
                    "the URDF's tip link origin", "The tip point in link 3's frame, coordinate {k} of (x, y, z)";
            }
        }
    };
}

/// A parameter field: one value, or one per link.
pub trait Field: Sized {
    /// Values in the field (the FMI variable's length).
    const LEN: usize;
    /// The field with every value `x`.
    fn filled(x: f64) -> Self;
    /// Checks every value against `rule`, naming it `name` or `name[k]`.
    fn check(&self, name: &str, rule: Rule) -> Result<(), ParamError>;
}

impl Field for f64 {
    const LEN: usize = 1;
    fn filled(x: f64) -> Self {
        x
    }
    fn check(&self, name: &str, rule: Rule) -> Result<(), ParamError> {
        check(name, *self, rule)
    }
}

impl<const N: usize> Field for [f64; N] {
    const LEN: usize = N;
    fn filled(x: f64) -> Self {
        [x; N]
    }
    fn check(&self, name: &str, rule: Rule) -> Result<(), ParamError> {
        for (k, &v) in self.iter().enumerate() {
            check(&format!("{name}[{}]", k + 1), v, rule)?;
        }
        Ok(())
    }
}

/// The defaults and the validation of [`ArmParams`] and [`MotorParams`], from the list.
macro_rules! defaults_and_validation {
    (
        {}
        arm { $( $af:ident : $aty:ty => $ah:ident $an:literal, $au:expr, $ad:expr, $ar:ident,
                 $asrc:literal, $adesc:literal; )* }
        motor { $( $mf:ident : $mty:ty => $mh:ident $mn:literal, $mu:expr, $md:expr, $mr:ident,
                   $msrc:literal, $mdesc:literal; )* }
        chain { $( $cf:ident : $cty:ty => $ch:ident $cn:literal, $cu:expr, $cd:tt,
                   $csrc:literal, $cdesc:literal; )* }
    ) => {
        /// A serial chain's description (docs/model.md §2.1) as the FMUs' parameters hold it,
        /// each joint's and link's URDF values, gravity, the damping matrix and the tip point.
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
        pub struct ChainParams {
            $( pub $cf: $cty, )*
        }

        impl Default for ChainParams {
            /// The thesis's arm in URDF's frame (scenarios/arms/thesis.urdf).
            fn default() -> Self {
                ChainParams { $( $cf: $cd, )* }
            }
        }

        impl ChainParams {
            /// The first value set away from its default, by its variable's name.
            pub fn first_set(&self) -> Option<(String, f64)> {
                let default = ChainParams::default();
                None$( .or_else(|| first_difference($cn, &self.$cf, &default.$cf)) )*
            }
        }

        impl ArmParams {
            /// The first value set away from its default, by its variable's name.
            pub fn first_set(&self) -> Option<(String, f64)> {
                let default = ArmParams::default();
                None$( .or_else(|| first_difference($an, &self.$af, &default.$af)) )*
            }
        }

        impl Default for ArmParams {
            fn default() -> Self {
                ArmParams { $( $af: Field::filled($ad), )* }
            }
        }

        impl Default for MotorParams {
            fn default() -> Self {
                MotorParams { $( $mf: Field::filled($md), )* }
            }
        }

        impl ArmParams {
            /// Refuses a non-physical link parameter, naming the first offender.
            pub fn validate(&self) -> Result<(), ParamError> {
                $( self.$af.check($an, Rule::$ar)?; )*
                Ok(())
            }
        }

        impl MotorParams {
            /// Refuses a non-physical motor constant, naming the first offender.
            pub fn validate(&self) -> Result<(), ParamError> {
                $( self.$mf.check($mn, Rule::$mr)?; )*
                Ok(())
            }
        }
    };
}

physical_parameters!(defaults_and_validation {});

/// A field's first value that differs from `default`'s, named `name` or `name[k]`.
fn first_difference<F: Field + AsValues>(
    name: &str,
    value: &F,
    default: &F,
) -> Option<(String, f64)> {
    let (values, defaults) = (value.values(), default.values());
    let k = (0..F::LEN).find(|&k| values[k] != defaults[k])?;
    let label = if F::LEN == 1 {
        name.to_string()
    } else {
        format!("{name}[{}]", k + 1)
    };
    Some((label, values[k]))
}

/// A field's values as a slice.
trait AsValues {
    fn values(&self) -> &[f64];
}

impl AsValues for f64 {
    fn values(&self) -> &[f64] {
        std::slice::from_ref(self)
    }
}

impl<const N: usize> AsValues for [f64; N] {
    fn values(&self) -> &[f64] {
        self
    }
}

/// A parameter that is not physical, or not used by the arm's description, named as in
/// docs/interface.md.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    pub name: String,
    pub value: f64,
    /// What is wrong, after "parameter NAME = VALUE".
    pub rule: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "parameter {} = {} {}", self.name, self.value, self.rule)
    }
}

impl std::error::Error for ParamError {}

/// The physical rule a scalar parameter must satisfy.
#[derive(Clone, Copy)]
pub enum Rule {
    Positive,
    NonNegative,
    /// In (0, 1], the centre-of-mass fraction.
    Fraction,
    Finite,
}

impl Rule {
    /// The closed bounds (min, max) an FMI variable can declare for the rule (its open ends are
    /// checked by [`check`]).
    pub const fn bounds(self) -> (Option<f64>, Option<f64>) {
        match self {
            Rule::Positive | Rule::NonNegative => (Some(0.0), None),
            Rule::Fraction => (Some(0.0), Some(1.0)),
            Rule::Finite => (None, None),
        }
    }
}

/// Checks `value` against `rule`, naming it `name` in the error.
pub fn check(name: &str, value: f64, rule: Rule) -> Result<(), ParamError> {
    let (ok, text) = match rule {
        Rule::Positive => (value > 0.0, "is not physical: it must be finite and > 0"),
        Rule::NonNegative => (value >= 0.0, "is not physical: it must be finite and >= 0"),
        Rule::Fraction => (
            value > 0.0 && value <= 1.0,
            "is not physical: it must lie in (0, 1]",
        ),
        Rule::Finite => (true, "is not physical: it must be finite"),
    };
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ParamError {
            name: name.to_string(),
            value,
            rule: text,
        })
    }
}

impl MotorParams {
    /// Inertia N² J_m the rotor adds to its joint (docs/model.md §3).
    pub fn reflected_inertia(&self) -> f64 {
        self.n_gear * self.n_gear * self.j_m
    }

    /// Viscous friction N² b_v the rotor adds to its joint (docs/model.md §3).
    pub fn reflected_friction(&self) -> f64 {
        self.n_gear * self.n_gear * self.b_v
    }
}

/// Which description of the arm the parameters give (docs/interface.md `structure`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Structure {
    /// The thesis's planar arm: m, l, cm, I, mu, g (docs/model.md §1, §2).
    #[default]
    Planar,
    /// A serial chain: the joint*, link*, gravity, damping and tip_xyz parameters (§2.1).
    Chain,
}

/// Everything the plant needs: the arm, by one of its two descriptions, and one motor per joint
/// (the motors differ only when parametric uncertainty perturbs them independently).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    pub structure: Structure,
    /// The planar arm (`structure` = 0).
    pub arm: ArmParams,
    /// The chain (`structure` = 1).
    pub chain: ChainParams,
    pub motors: [MotorParams; 3],
}

impl PlantParams {
    /// Refuses a non-physical parameter, and one of the description `structure` does not use
    /// that is set away from its default (each quantity has one way to be set), naming it.
    pub fn validate(&self) -> Result<(), ParamError> {
        let unused = |(name, value)| ParamError {
            name,
            value,
            rule: match self.structure {
                Structure::Planar => {
                    "is set, but structure = 0 (the planar arm of m, l, cm, I, mu, g) does not use \
                     it: set structure = 1 to describe a chain, or leave it at its default"
                }
                Structure::Chain => {
                    "is set, but structure = 1 (a chain: joint*, link*, gravity, damping, \
                     tip_xyz) does not use it: set the chain's own parameter (link*_mass for m, \
                     joint*_xyz and tip_xyz for l, link*_com for cm, link*_inertia for I, \
                     damping for mu, gravity for g), or leave it at its default"
                }
            },
        };
        match self.structure {
            Structure::Planar => {
                self.arm.validate()?;
                self.chain
                    .first_set()
                    .map_or(Ok(()), |set| Err(unused(set)))?;
            }
            Structure::Chain => {
                self.arm
                    .first_set()
                    .map_or(Ok(()), |set| Err(unused(set)))?;
                self.chain.validate()?;
            }
        }
        for (k, motor) in self.motors.iter().enumerate() {
            motor.validate().map_err(|e| ParamError {
                name: format!("{}[{}]", e.name, k + 1),
                ..e
            })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_physical() {
        PlantParams::default().validate().unwrap();
    }

    #[test]
    fn errors_name_the_parameter() {
        let mut p = PlantParams::default();
        p.arm.m[1] = -0.1;
        let e = p.validate().unwrap_err();
        assert_eq!(e.name, "m[2]");
        assert!(e.to_string().contains("m[2] = -0.1"), "{e}");

        let mut p = PlantParams::default();
        p.arm.cm[2] = 1.5;
        assert_eq!(p.validate().unwrap_err().name, "cm[3]");

        let mut p = PlantParams::default();
        p.motors[0].l_a = 0.0;
        assert_eq!(p.validate().unwrap_err().name, "L_a[1]");

        let mut p = PlantParams::default();
        p.arm.mu[0] = f64::NAN;
        assert_eq!(p.validate().unwrap_err().name, "mu[1]");

        let mut p = PlantParams::default();
        p.motors[2].n_gear = f64::INFINITY;
        assert_eq!(p.validate().unwrap_err().name, "N_gear[3]");
    }

    #[test]
    fn default_inertia_is_the_uniform_rod() {
        let a = ArmParams::default();
        let rod = a.m[0] * a.l[0] * a.l[0] / 12.0;
        assert!((a.inertia[0] - rod).abs() < 1e-8);
    }
}
