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

/// The physical parameters, listed once (docs/model.md §4): for each, its field in [`ArmParams`]
/// or [`MotorParams`] and the field's type (per link, or one value), the handle and the FMI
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
                    "thesis Table 1 (Pittman GM9413-3)", "Rotor viscous friction";
                j_m: f64 => J_M "J_m", Some("kg.m2"), 2.8e-6, Positive, "thesis Table 1", "Rotor inertia";
                k_m: f64 => K_M "K_m", Some("N.m/A"), 3.95e-2, Positive, "thesis Table 1",
                    "Motor torque constant";
                k_g: f64 => K_G "K_g", Some("V.s/rad"), 3.95e-2, Positive, "thesis Table 1",
                    "Motor back-EMF constant";
                r_a: f64 => R_A "R_a", Some("Ohm"), 8.33, Positive, "thesis Table 1", "Armature resistance";
                l_a: f64 => L_A "L_a", Some("H"), 6.17e-3, Positive, "thesis Table 1", "Armature inductance";
                n_gear: f64 => N_GEAR "N_gear", None, 40.0, Positive,
                    "docs/model.md 3: tau_p/(K_m i_ap) = 40.4, rounded", "Gear ratio N";
                v_max: f64 => V_MAX "V_max", Some("V"), 12.0, Positive, "thesis Table 1",
                    "Supply voltage limit";
                i_peak: f64 => I_PEAK "i_peak", Some("A"), 1.44, Positive, "thesis Table 1",
                    "Peak armature current (data sheet; for reference)";
                tau_peak: f64 => TAU_PEAK "tau_peak", Some("N.m"), 2.3, Positive, "thesis Table 1",
                    "Peak output torque (data sheet; for reference)";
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

impl Field for [f64; 3] {
    const LEN: usize = 3;
    fn filled(x: f64) -> Self {
        [x; 3]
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
    ) => {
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

/// A parameter that is not physical, named as in docs/interface.md.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    pub name: String,
    pub value: f64,
    pub rule: &'static str,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parameter {} = {} is not physical: it {}",
            self.name, self.value, self.rule
        )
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
        Rule::Positive => (value > 0.0, "must be finite and > 0"),
        Rule::NonNegative => (value >= 0.0, "must be finite and >= 0"),
        Rule::Fraction => (value > 0.0 && value <= 1.0, "must lie in (0, 1]"),
        Rule::Finite => (true, "must be finite"),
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

/// Everything the plant needs: the arm and one motor per joint (the motors differ only when
/// parametric uncertainty perturbs them independently).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantParams {
    pub arm: ArmParams,
    pub motors: [MotorParams; 3],
}

impl PlantParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        self.arm.validate()?;
        // All three motors carry the same user-set constants; the first names them.
        self.motors.iter().try_for_each(MotorParams::validate)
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
        assert_eq!(p.validate().unwrap_err().name, "L_a");

        let mut p = PlantParams::default();
        p.arm.mu[0] = f64::NAN;
        assert_eq!(p.validate().unwrap_err().name, "mu[1]");

        let mut p = PlantParams::default();
        p.motors[2].n_gear = f64::INFINITY;
        assert_eq!(p.validate().unwrap_err().name, "N_gear");
    }

    #[test]
    fn default_inertia_is_the_uniform_rod() {
        let a = ArmParams::default();
        let rod = a.m[0] * a.l[0] * a.l[0] / 12.0;
        assert!((a.inertia[0] - rod).abs() < 1e-8);
    }
}
