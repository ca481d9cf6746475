//! The closed loop's connections and mode parameters, read from arm-interface/coupling.toml
//! (docs/interface.md §2), the table armsim's master and SSP writer read too. Its comments say
//! what each field means.

use serde::Deserialize;
use std::collections::BTreeMap;

/// The table, compiled in: the master runs the coupling it was built with.
const TABLE: &str = include_str!("../../arm-interface/coupling.toml");

#[derive(Deserialize)]
struct Table {
    modes: BTreeMap<String, ModeParameters>,
    connection: Vec<Connection>,
    units: Units,
    record: Record,
}

/// The units a master converts between the coupling's and a plant's, and the other spellings
/// of the coupling's units.
#[derive(Deserialize)]
struct Units {
    conversions: Vec<Conversion>,
    aliases: BTreeMap<String, Vec<String>>,
}

/// plant value = factor · coupling value.
#[derive(Deserialize)]
struct Conversion {
    coupling: String,
    plant: String,
    factor: f64,
}

/// The record's names: the prefixes of a shadowed plant output and of the controller's outputs,
/// and the plant's true state with its units.
#[derive(Deserialize)]
pub struct Record {
    pub shadowed: String,
    pub controller: String,
    true_state: BTreeMap<String, String>,
}

#[derive(Deserialize)]
struct ModeParameters {
    plant: BTreeMap<String, toml::Value>,
    controller: BTreeMap<String, toml::Value>,
}

#[derive(Deserialize)]
struct Connection {
    from: String,
    to: String,
    #[serde(default)]
    unit: String,
    modes: Vec<String>,
    couplings: Option<Vec<String>>,
    #[serde(default)]
    optional: bool,
    #[serde(default)]
    unless: BTreeMap<String, toml::Value>,
    #[serde(default)]
    sets: BTreeMap<String, toml::Value>,
}

/// A parameter's value as the master's NAME=VALUE text.
fn text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(x) => x.to_string(),
        toml::Value::Boolean(b) => b.to_string(),
        other => format!("{other:?}"),
    }
}

fn pairs(map: &BTreeMap<String, toml::Value>) -> Vec<(String, String)> {
    map.iter().map(|(k, v)| (k.clone(), text(v))).collect()
}

/// The connections of one run, by direction (output names, input names), and the parameters
/// the mode and the connections set on each FMU.
#[derive(Debug, Default, PartialEq)]
pub struct Wiring {
    pub to_controller: (Vec<String>, Vec<String>),
    pub to_plant: (Vec<String>, Vec<String>),
    pub plant_params: Vec<(String, String)>,
    pub controller_params: Vec<(String, String)>,
}

/// The table, parsed once.
fn table() -> Result<&'static Table, String> {
    static PARSED: std::sync::OnceLock<Result<Table, String>> = std::sync::OnceLock::new();
    PARSED
        .get_or_init(|| toml::from_str(TABLE).map_err(|e| format!("coupling.toml: {e}")))
        .as_ref()
        .map_err(Clone::clone)
}

/// The factor from the coupling's unit to a plant's declared one (plant value per coupling
/// value): 1 for the same unit or another spelling of it, the table's conversion where it has
/// one, else None.
pub fn conversion(coupling: &str, declared: &str) -> Result<Option<f64>, String> {
    let units = &table()?.units;
    let spelled = units
        .aliases
        .get(coupling)
        .is_some_and(|a| a.iter().any(|x| x == declared));
    if declared == coupling || spelled {
        return Ok(Some(1.0));
    }
    Ok(units
        .conversions
        .iter()
        .find(|c| c.coupling == coupling && c.plant == declared)
        .map(|c| c.factor))
}

/// The plant units the coupling's unit converts to.
pub fn converts_to(coupling: &str) -> Result<Vec<String>, String> {
    let units = &table()?.units;
    Ok(units
        .conversions
        .iter()
        .filter(|c| c.coupling == coupling)
        .map(|c| c.plant.clone())
        .collect())
}

/// The record's names (coupling.toml's [record]).
pub fn record() -> Result<&'static Record, String> {
    Ok(&table()?.record)
}

fn mode_parameters<'a>(table: &'a Table, mode: &str) -> Result<&'a ModeParameters, String> {
    let modes = table.modes.keys().cloned().collect::<Vec<_>>().join(", ");
    table
        .modes
        .get(mode)
        .ok_or_else(|| format!("mode {mode}: use one of {modes}"))
}

impl Connection {
    fn in_run(&self, mode: &str, coupling: &str) -> bool {
        let in_coupling = self
            .couplings
            .as_ref()
            .is_none_or(|cs| cs.iter().any(|x| x == coupling));
        self.modes.iter().any(|m| m == mode) && in_coupling
    }

    /// (fmu, name) of both ends.
    fn ends(&self) -> [(&str, &str); 2] {
        [&self.from, &self.to].map(|end| end.split_once('.').unwrap_or(("", end)))
    }
}

/// A name on the plant's side of the loop, as the coupling calls it: the plant end of a
/// connection (a vector, `key[1..3]`), a mode parameter (a scalar), or the true angles and
/// speeds `q` and `qd`, which the loop does not connect but the abort check and the record use.
#[derive(Clone, Debug, PartialEq)]
pub struct Signal {
    pub key: String,
    /// The coupling's unit ("" for a parameter).
    pub unit: String,
    /// What it must be on the plant: "output", "input" or "parameter".
    pub causality: &'static str,
    /// The mode's loop cannot run without it.
    pub required: bool,
    pub scalar: bool,
}

/// The plant-side signals of `mode` in `coupling` (armsim/plant.py's `signals`): the plant ends of
/// the connections (optional ones included), the mode's plant parameters, then `q` and `qd`.
pub fn signals(mode: &str, coupling: &str) -> Result<Vec<Signal>, String> {
    let table = table()?;
    let params = mode_parameters(table, mode)?;
    let mut out = Vec::new();
    for c in table.connection.iter().filter(|c| c.in_run(mode, coupling)) {
        let [(source, output), (target, input)] = c.ends();
        let (key, causality) = match (source, target) {
            ("plant", _) => (output, "output"),
            (_, "plant") => (input, "input"),
            _ => continue,
        };
        out.push(Signal {
            key: key.to_string(),
            unit: c.unit.clone(),
            causality,
            required: !c.optional,
            scalar: false,
        });
    }
    for key in params.plant.keys() {
        out.push(Signal {
            key: key.clone(),
            unit: String::new(),
            causality: "parameter",
            required: false,
            scalar: true,
        });
    }
    for (key, unit) in &table.record.true_state {
        out.push(Signal {
            key: key.to_string(),
            unit: unit.to_string(),
            causality: "output",
            required: false,
            scalar: false,
        });
    }
    Ok(out)
}

/// Every plant-side name of the coupling, in any mode (in the order of the modes' signals).
pub fn plant_keys() -> Result<Vec<String>, String> {
    let mut keys: Vec<String> = Vec::new();
    for mode in table()?.modes.keys() {
        for s in signals(mode, "sequential")? {
            if !keys.contains(&s.key) {
                keys.push(s.key);
            }
        }
    }
    Ok(keys)
}

/// The wiring of `mode` in the `coupling` (the table's "sequential" or "jacobi"). `has(fmu,
/// name)` tells whether the FMU ("plant" or "controller") has a variable; `controller_params` are
/// the user's, which an optional connection's `unless` is checked against.
pub fn wiring(
    mode: &str,
    coupling: &str,
    has: impl Fn(&str, &str) -> bool,
    controller_params: &[(String, String)],
) -> Result<Wiring, String> {
    let table = table()?;
    let params = mode_parameters(table, mode)?;
    let mut w = Wiring {
        plant_params: pairs(&params.plant),
        controller_params: pairs(&params.controller),
        ..Wiring::default()
    };
    for c in table.connection.iter().filter(|c| c.in_run(mode, coupling)) {
        let [(source, output), (target, input)] = c.ends();
        if c.optional {
            let offered =
                has(source, &format!("{output}[1]")) && has(target, &format!("{input}[1]"));
            let excluded = c.unless.iter().any(|(name, value)| {
                controller_params
                    .iter()
                    .any(|(n, v)| n == name && *v == text(value))
            });
            if !offered || excluded {
                continue;
            }
        }
        let side = match target {
            "controller" => &mut w.to_controller,
            "plant" => &mut w.to_plant,
            other => return Err(format!("coupling.toml: {} names no FMU ({other})", c.to)),
        };
        side.0.extend(crate::names(output));
        side.1.extend(crate::names(input));
        w.controller_params.extend(pairs(&c.sets));
    }
    Ok(w)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(base: &str) -> Vec<String> {
        crate::names(base).collect()
    }

    #[test]
    fn motor_mode_wires_the_currents_where_both_fmus_have_them() {
        let all = |_: &str, _: &str| true;
        let w = wiring("motor", "sequential", all, &[]).unwrap();
        let meas = [names("q_meas"), names("qd_meas")].concat();
        assert_eq!(w.to_controller.0, [meas.clone(), names("i")].concat());
        assert_eq!(w.to_controller.1, [meas.clone(), names("i_meas")].concat());
        assert_eq!(w.to_plant, (names("V"), names("V")));
        let measured = ("current_measured".into(), "true".into());
        assert!(w.controller_params.contains(&measured));
        assert_eq!(w.plant_params, [("actuator_mode".into(), "0".into())]);
        // A plant without currents, a delayed command, or a Jacobi master: no current.
        let no_currents = |fmu: &str, name: &str| !(fmu == "plant" && name == "i[1]");
        let without = wiring("motor", "sequential", no_currents, &[]).unwrap();
        assert_eq!(without.to_controller.0, meas);
        let delay = [("command_delay".into(), "1".into())];
        let delayed = wiring("motor", "sequential", all, &delay).unwrap();
        assert_eq!(delayed.to_controller.1, meas);
        let jacobi = wiring("motor", "jacobi", all, &[]).unwrap();
        assert_eq!(jacobi.to_controller.0, meas);
        assert!(!jacobi.controller_params.contains(&measured));
    }

    #[test]
    fn torque_mode_sends_tau_and_an_unknown_mode_is_refused() {
        let w = wiring("torque", "sequential", |_, _| true, &[]).unwrap();
        assert_eq!(w.to_plant, (names("tau"), names("tau")));
        assert_eq!(w.controller_params, [("output_mode".into(), "1".into())]);
        let e = wiring("current", "sequential", |_, _| true, &[]).unwrap_err();
        assert_eq!(e, "mode current: use one of motor, torque");
    }

    #[test]
    fn the_plant_side_signals_of_each_mode() {
        let keys = |mode, coupling| -> Vec<(String, &str, bool)> {
            signals(mode, coupling)
                .unwrap()
                .into_iter()
                .map(|s| (s.key, s.causality, s.required))
                .collect()
        };
        let s = |k: &str, c, r| (k.to_string(), c, r);
        let (tail, meas) = (
            [
                s("actuator_mode", "parameter", false),
                s("q", "output", false),
                s("qd", "output", false),
            ],
            [s("q_meas", "output", true), s("qd_meas", "output", true)],
        );
        let motor = [
            &meas[..],
            &[s("i", "output", false), s("V", "input", true)],
            &tail,
        ]
        .concat();
        assert_eq!(keys("motor", "sequential"), motor);
        let jacobi = [&meas[..], &[s("V", "input", true)], &tail].concat();
        assert_eq!(keys("motor", "jacobi"), jacobi);
        let torque = [&meas[..], &[s("tau", "input", true)], &tail].concat();
        assert_eq!(keys("torque", "sequential"), torque);
        let units: Vec<String> = signals("motor", "sequential")
            .unwrap()
            .into_iter()
            .map(|s| s.unit)
            .collect();
        assert_eq!(units, ["rad", "rad/s", "A", "V", "", "rad", "rad/s"]);
        let all = [
            "q_meas",
            "qd_meas",
            "i",
            "V",
            "actuator_mode",
            "q",
            "qd",
            "tau",
        ];
        assert_eq!(plant_keys().unwrap(), all);
    }
}
