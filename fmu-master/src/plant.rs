//! A plant of another make: its variables bound to the coupling's plant-side names
//! (`--plant-name KEY=NAME1,NAME2,NAME3`), their units checked against the coupling's and
//! converted where arm-master can (deg and deg/s), the same rules as armsim/plant.py's.
//!
//! The coupling (arm-interface/coupling.toml, src/table.rs) speaks of `q_meas[k]`, `V[k]`,
//! `actuator_mode`, …; a binding says which plant variable each of those is and the factor from
//! the coupling's unit to the plant's (plant value = factor · coupling value). An unmapped key is
//! the plant's own name where the plant has it (ArmPlant's names are the coupling's).

use crate::table::{self, Signal};
use crate::Fmu;

/// How many close names an error lists.
const SHOWN: usize = 8;

/// One coupling element on the plant: the plant's variable and the factor from the coupling's
/// unit to the plant's.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    pub plant: String,
    pub factor: f64,
}

/// The coupling elements (`q_meas[2]`, `actuator_mode`) the plant offers, in the order of the
/// mode's signals (table::signals).
#[derive(Clone, Debug, Default)]
pub struct Bindings {
    list: Vec<(String, Binding)>,
}

impl Bindings {
    pub fn get(&self, coupling_name: &str) -> Option<&Binding> {
        self.list
            .iter()
            .find(|(c, _)| c == coupling_name)
            .map(|(_, b)| b)
    }

    /// The plant's name of a coupling name, and the factor (an unbound name is the plant's own).
    pub fn plant(&self, coupling_name: &str) -> (String, f64) {
        match self.get(coupling_name) {
            Some(b) => (b.plant.clone(), b.factor),
            None => (coupling_name.to_string(), 1.0),
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = &(String, Binding)> {
        self.list.iter()
    }
}

/// One `--plant-name` value: `KEY=NAME1,NAME2,NAME3` (a vector) or `KEY=NAME` (a scalar).
pub fn parse(text: &str) -> Result<(String, Vec<String>), String> {
    let Some((key, names)) = text.split_once('=') else {
        return Err(format!(
            "--plant-name {text}: use KEY=NAME1,NAME2,NAME3 or KEY=NAME"
        ));
    };
    let names: Vec<String> = names.split(',').map(|n| n.trim().to_string()).collect();
    if key.trim().is_empty() || names.iter().any(|n| n.is_empty()) {
        return Err(format!(
            "--plant-name {text}: use KEY=NAME1,NAME2,NAME3 or KEY=NAME (no empty names)"
        ));
    }
    Ok((key.trim().to_string(), names))
}

/// Levenshtein distance, by characters.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = (diagonal + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(above + 1);
            diagonal = above;
        }
    }
    row[b.len()]
}

/// The candidates closest to `name` first (edit distance, then the order of the file): the first
/// few, and how many there are.
pub fn closest(name: &str, candidates: &[String]) -> String {
    let mut ranked: Vec<&String> = candidates.iter().collect();
    ranked.sort_by_key(|c| distance(name, c));
    let shown: Vec<&str> = ranked.iter().take(SHOWN).map(|s| s.as_str()).collect();
    match candidates.len() {
        0 => "none".to_string(),
        n if n > SHOWN => format!("{}, … ({n} in all)", shown.join(", ")),
        _ => shown.join(", "),
    }
}

fn plural(causality: &str) -> &'static str {
    match causality {
        "output" => "outputs",
        "input" => "inputs",
        _ => "parameters",
    }
}

/// The factor from the coupling's unit to the unit the plant declares for `name` (1 where it
/// declares none, or the same); another unit is an error naming the variable and both units.
fn factor(plant: &Fmu, signal: &Signal, name: &str) -> Result<f64, String> {
    let Some(declared) = plant.unit(name) else {
        return Ok(1.0);
    };
    if signal.unit.is_empty() {
        return Ok(1.0);
    }
    if let Some(f) = table::conversion(&signal.unit, declared)? {
        return Ok(f);
    }
    let convertible: Vec<String> = table::converts_to(&signal.unit)?
        .iter()
        .map(|p| format!("'{p}'"))
        .collect();
    let also = if convertible.is_empty() {
        String::new()
    } else {
        format!(" or {}, which arm-master converts", convertible.join(", "))
    };
    Err(format!(
        "plant {}: {}: '{name}' is in '{declared}'; the coupling's {} is in '{}'{also}",
        plant.model, signal.key, signal.key, signal.unit
    ))
}

/// The plant's variables of a causality, by the names of its modelDescription.xml.
fn of_causality(plant: &Fmu, causality: &str) -> Vec<String> {
    plant
        .described
        .iter()
        .filter(|(_, c)| *c == causality)
        .map(|(n, _)| n.clone())
        .collect()
}

/// The bindings of the coupling elements of `mode` in `coupling` that the plant offers, from the
/// user's `names` (KEY → the plant's names) and the plant's own names. A mapped name must exist
/// with the key's causality (outputs for the measurements and `q`, `qd`; inputs for the commands;
/// a parameter for `actuator_mode`), be a Real for a vector, and have a unit the coupling's or one
/// arm-master converts; what the mode requires must be there. The errors name the key and list
/// the plant's variables of the right causality, closest first.
pub fn resolve(
    plant: &Fmu,
    names: &[(String, Vec<String>)],
    mode: &str,
    coupling: &str,
) -> Result<Bindings, String> {
    let needed = table::signals(mode, coupling)?;
    let known = table::plant_keys()?;
    for (k, (key, _)) in names.iter().enumerate() {
        if !known.contains(key) {
            return Err(format!(
                "--plant-name {key}: not a name of the coupling (use one of {})",
                known.join(", ")
            ));
        }
        if names[..k].iter().any(|(other, _)| other == key) {
            return Err(format!("--plant-name {key} is given twice"));
        }
    }
    let model = &plant.model;
    let mut out = Bindings::default();
    for signal in &needed {
        let key = &signal.key;
        let coupling_names: Vec<String> = if signal.scalar {
            vec![key.clone()]
        } else {
            crate::names(key).collect()
        };
        let kind = plural(signal.causality);
        let given = names.iter().find(|(k, _)| k == key).map(|(_, n)| n);
        let plant_names = match given {
            None => {
                // The plant's own names stand for the coupling's only with the key's causality
                // (a plant's measured `V` outputs are not its voltage inputs).
                let offered = |n: &String| {
                    plant
                        .element(n)
                        .is_some_and(|e| e.causality == signal.causality)
                };
                if !coupling_names.iter().all(offered) {
                    if signal.required {
                        let usage = if signal.scalar {
                            "NAME"
                        } else {
                            "NAME1,NAME2,NAME3"
                        };
                        return Err(format!(
                            "plant {model} has no '{}', which the {mode} mode's coupling needs as \
                             {key}: map it with --plant-name {key}={usage} (its {kind}, closest \
                             first: {})",
                            coupling_names[0],
                            closest(&coupling_names[0], &of_causality(plant, signal.causality))
                        ));
                    }
                    continue;
                }
                coupling_names.clone()
            }
            Some(given) => {
                if given.len() != coupling_names.len() {
                    let shape = if signal.scalar {
                        "a scalar: give one name, KEY=NAME"
                    } else {
                        "a vector: give three names, KEY=NAME1,NAME2,NAME3"
                    };
                    return Err(format!(
                        "--plant-name {key}: {key} is {shape} (got {})",
                        given.join(",")
                    ));
                }
                for (k, name) in given.iter().enumerate() {
                    let candidates = || closest(name, &of_causality(plant, signal.causality));
                    if given[..k].contains(name) {
                        return Err(format!("--plant-name {key}: '{name}' is given twice"));
                    }
                    let Some(e) = plant.element(name) else {
                        return Err(format!(
                            "--plant-name {key}: plant {model} has no variable '{name}' (its \
                             {kind}, closest first: {})",
                            candidates()
                        ));
                    };
                    if e.size > 1 && !name.ends_with(']') {
                        return Err(format!(
                            "--plant-name {key}: '{name}' is an array of {}: map its elements, \
                             {name}[1],{name}[2],…",
                            e.size
                        ));
                    }
                    if e.causality != signal.causality {
                        return Err(format!(
                            "--plant-name {key}: '{name}' is {} of plant {model}, not {} (its \
                             {kind}, closest first: {})",
                            article(e.causality),
                            article(signal.causality),
                            candidates()
                        ));
                    }
                }
                given.clone()
            }
        };
        for (c, name) in coupling_names.iter().zip(&plant_names) {
            if let Some(e) = plant.element(name) {
                if !signal.scalar && e.kind != "Real" {
                    return Err(format!(
                        "plant {model}: {key}: '{name}' is an {} variable; the coupling's {key} \
                         is Real",
                        e.kind
                    ));
                }
            }
            let binding = Binding {
                plant: name.clone(),
                factor: factor(plant, signal, name)?,
            };
            out.list.push((c.clone(), binding));
        }
    }
    Ok(out)
}

fn article(causality: &str) -> String {
    match causality {
        "input" | "output" | "other" => format!("an {causality}"),
        c => format!("a {c}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_ranked_by_edit_distance() {
        assert_eq!(distance("kitten", "sitting"), 3);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("q_meas[1]", "q_meas[1]"), 0);
        let candidates: Vec<String> = ["tip_x", "arm.phi1", "arm.phi2", "q[1]"]
            .map(String::from)
            .to_vec();
        assert_eq!(
            closest("arm.ph1", &candidates),
            "arm.phi1, arm.phi2, tip_x, q[1]"
        );
        let many: Vec<String> = (0..10).map(|k| format!("x{k}")).collect();
        assert!(closest("x9", &many).starts_with("x9, x0"));
        assert!(closest("x9", &many).ends_with("… (10 in all)"));
    }

    #[test]
    fn a_plant_name_is_a_key_and_one_or_three_names() {
        assert_eq!(
            parse("q_meas=a,b, c").unwrap(),
            (
                "q_meas".to_string(),
                vec!["a".into(), "b".into(), "c".into()]
            )
        );
        assert_eq!(
            parse("actuator_mode=mode").unwrap(),
            ("actuator_mode".to_string(), vec!["mode".into()])
        );
        assert!(parse("q_meas").is_err());
        assert!(parse("q_meas=a,,c").is_err());
    }

    #[test]
    fn units_their_aliases_and_conversions_come_from_the_table() {
        let factor = |c, p| table::conversion(c, p).unwrap();
        assert_eq!(factor("N.m", "Nm"), Some(1.0));
        assert_eq!(factor("N.m", "N·m"), Some(1.0));
        assert_eq!(factor("N.m", "N"), None);
        assert_eq!(factor("rad", "rad"), Some(1.0));
        // The table's number is 180/π to the last bit.
        assert_eq!(factor("rad", "deg"), Some(180.0 / std::f64::consts::PI));
        assert_eq!(factor("rad/s", "deg/s"), Some(180.0 / std::f64::consts::PI));
        assert_eq!(table::converts_to("rad").unwrap(), ["deg"]);
    }
}
