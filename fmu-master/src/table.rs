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

/// The wiring of `mode` in the `coupling` (the table's "sequential" or "jacobi"). `has(fmu,
/// name)` tells whether the FMU ("plant" or "controller") has a variable; `controller_params` are
/// the user's, which an optional connection's `unless` is checked against.
pub fn wiring(
    mode: &str,
    coupling: &str,
    has: impl Fn(&str, &str) -> bool,
    controller_params: &[(String, String)],
) -> Result<Wiring, String> {
    let table: Table = toml::from_str(TABLE).map_err(|e| format!("coupling.toml: {e}"))?;
    let modes = table.modes.keys().cloned().collect::<Vec<_>>().join(", ");
    let params = table
        .modes
        .get(mode)
        .ok_or_else(|| format!("mode {mode}: use one of {modes}"))?;
    let mut w = Wiring {
        plant_params: pairs(&params.plant),
        controller_params: pairs(&params.controller),
        ..Wiring::default()
    };
    for c in &table.connection {
        let in_coupling = c
            .couplings
            .as_ref()
            .is_none_or(|cs| cs.iter().any(|x| x == coupling));
        if !c.modes.iter().any(|m| m == mode) || !in_coupling {
            continue;
        }
        let ends = [&c.from, &c.to].map(|end| end.split_once('.').unwrap_or(("", end)));
        let [(source, output), (target, input)] = ends;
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
}
