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

/// Uniform rod of the thesis's Table 3: m = 0.275 kg, l = 0.157 m, I = m l²/12.
const LINK_MASS: f64 = 0.275;
const LINK_LENGTH: f64 = 0.157;

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            m: [LINK_MASS; 3],
            l: [LINK_LENGTH; 3],
            cm: [0.5; 3],
            inertia: [5.6487e-4; 3],
            mu: [0.15; 3],
            g: 9.81,
        }
    }
}

impl Default for MotorParams {
    fn default() -> Self {
        MotorParams {
            b_v: 7.6e-7,
            j_m: 2.8e-6,
            k_m: 3.95e-2,
            k_g: 3.95e-2,
            r_a: 8.33,
            l_a: 6.17e-3,
            n_gear: 40.0,
            v_max: 12.0,
            i_peak: 1.44,
            tau_peak: 2.3,
        }
    }
}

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

fn check_vec(name: &str, values: &[f64; 3], rule: Rule) -> Result<(), ParamError> {
    for (k, &v) in values.iter().enumerate() {
        check(&format!("{name}[{}]", k + 1), v, rule)?;
    }
    Ok(())
}

impl ArmParams {
    /// Refuses a non-physical link parameter, naming the first offender.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_vec("m", &self.m, Rule::Positive)?;
        check_vec("l", &self.l, Rule::Positive)?;
        check_vec("cm", &self.cm, Rule::Fraction)?;
        check_vec("I", &self.inertia, Rule::Positive)?;
        check_vec("mu", &self.mu, Rule::NonNegative)?;
        check("g", self.g, Rule::NonNegative)
    }
}

impl MotorParams {
    /// Refuses a non-physical motor constant, naming the first offender.
    pub fn validate(&self) -> Result<(), ParamError> {
        check("b_v", self.b_v, Rule::NonNegative)?;
        check("J_m", self.j_m, Rule::Positive)?;
        check("K_m", self.k_m, Rule::Positive)?;
        check("K_g", self.k_g, Rule::Positive)?;
        check("R_a", self.r_a, Rule::Positive)?;
        check("L_a", self.l_a, Rule::Positive)?;
        check("N_gear", self.n_gear, Rule::Positive)?;
        check("V_max", self.v_max, Rule::Positive)?;
        check("i_peak", self.i_peak, Rule::Positive)?;
        check("tau_peak", self.tau_peak, Rule::Positive)
    }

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
