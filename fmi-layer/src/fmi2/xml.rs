//! modelDescription.xml, written from the model's [`ModelInfo`] and variable table.
//!
//! The writer also checks the table against the FMI 2.0 rules for causality, variability,
//! initial and start (§2.2.7) and the ModelStructure rules (§2.2.8), so a table mistake fails
//! the packaging instead of shipping.

use crate::logger::CATEGORIES;
use crate::model::{Model, ModelInfo};
use crate::units;
use crate::variables::{Causality, Dep, Initial, Kind, Start, Var, VarDef, Variability};
use quick_xml::events::{BytesDecl, Event};
use quick_xml::Writer;
use std::collections::BTreeSet;
use std::io;

/// A number as xs:double, shortest round-trip form.
pub fn fmt_real(x: f64) -> String {
    if x == 0.0 || (1e-4..1e15).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A value of `kind` as modelDescription.xml writes it (Booleans as true/false).
pub(crate) fn value_text(kind: Kind, x: f64) -> String {
    match kind {
        Kind::Real => fmt_real(x),
        Kind::Integer => (x as i64).to_string(),
        Kind::Boolean => (x != 0.0).to_string(),
    }
}

/// The `min` and `max` attributes of a variable (Booleans have none).
pub(crate) fn bounds(d: &VarDef) -> Vec<(&'static str, String)> {
    if d.var.kind == Kind::Boolean {
        return Vec::new();
    }
    [("min", d.min), ("max", d.max)]
        .into_iter()
        .filter_map(|(name, bound)| bound.map(|x| (name, value_text(d.var.kind, x))))
        .collect()
}

pub(crate) fn lower<T: std::fmt::Debug>(x: T) -> String {
    let s = format!("{x:?}");
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_ascii_lowercase().to_string() + c.as_str())
        .unwrap_or_default()
}

/// 1-based ScalarVariable index of element `k` of `var`.
fn index_of(var: Var, k: usize) -> usize {
    var.vr as usize + k + 1
}

/// The `dependencies` attribute, or `None` to leave it out (depends on all knowns).
fn dependency_indices(def: &VarDef, k: usize, deps: &[Dep]) -> Result<Option<String>, String> {
    let mut set = BTreeSet::new();
    for dep in deps {
        match *dep {
            Dep::AllKnowns => return Ok(None),
            Dep::Same(v) if v.len == 1 => {
                set.insert(index_of(v, 0));
            }
            Dep::Same(v) if v.len == def.var.len => {
                set.insert(index_of(v, k));
            }
            Dep::Same(v) => {
                return Err(format!(
                    "{}: Dep::Same on a variable of length {} (needs {} or 1)",
                    def.name, v.len, def.var.len
                ))
            }
            Dep::All(v) => set.extend((0..v.len).map(|j| index_of(v, j))),
        }
    }
    let list: Vec<String> = set.iter().map(|i| i.to_string()).collect();
    Ok(Some(list.join(" ")))
}

/// Outputs and state derivatives: the unknowns of ModelStructure.
pub(crate) fn is_unknown(d: &VarDef) -> bool {
    d.causality == Causality::Output || d.derivative_of.is_some()
}

/// Number of continuous states the table declares (through `derivative_of`).
pub fn state_count(table: &[VarDef]) -> usize {
    table
        .iter()
        .filter(|d| d.derivative_of.is_some())
        .map(|d| d.var.len)
        .sum()
}

/// The FMI 2.0 combination rules this layer relies on.
pub(crate) fn check_table(table: &[VarDef]) -> Result<(), String> {
    let mut problems = Vec::new();
    for (i, d) in table.iter().enumerate() {
        if d.var.index != i {
            problems.push(format!(
                "{}: handle index {} at position {i}",
                d.name, d.var.index
            ));
        }
        if d.description.is_empty() {
            problems.push(format!("{}: no description", d.name));
        }
        if let Some(u) = d.unit {
            if units::lookup(u).is_none() {
                problems.push(format!("{}: unknown unit '{u}'", d.name));
            }
        }
        let has_start = d.start != Start::None;
        match d.causality {
            Causality::Parameter => {
                if d.initial != Some(Initial::Exact) || !has_start {
                    problems.push(format!(
                        "{}: a parameter needs initial=exact and a start",
                        d.name
                    ));
                }
                if !matches!(d.variability, Variability::Fixed | Variability::Tunable) {
                    problems.push(format!("{}: a parameter must be fixed or tunable", d.name));
                }
            }
            Causality::Input => {
                if d.initial.is_some() || !has_start {
                    problems.push(format!("{}: an input needs a start and no initial", d.name));
                }
            }
            Causality::Output | Causality::Local => {
                if d.initial != Some(Initial::Calculated) || has_start {
                    problems.push(format!(
                        "{}: outputs are initial=calculated, without start",
                        d.name
                    ));
                }
            }
        }
        if d.var.kind == Kind::Real
            && d.variability == Variability::Discrete
            && d.causality == Causality::Input
        {
            problems.push(format!("{}: Real inputs are continuous here", d.name));
        }
        let is_state = |v: Var| table.iter().any(|e| e.derivative_of == Some(v));
        let knowns_ok = |deps: &[Dep], allow_params: bool| {
            deps.iter().all(|dep| match *dep {
                Dep::Same(v) | Dep::All(v) => {
                    let c = table[v.index].causality;
                    c == Causality::Input
                        || (!allow_params && is_state(v))
                        || (allow_params && c == Causality::Parameter)
                }
                Dep::AllKnowns => true,
            })
        };
        if !knowns_ok(d.depends, false) {
            problems.push(format!(
                "{}: output dependencies must be inputs or states",
                d.name
            ));
        }
        if !knowns_ok(d.initial_depends, true) {
            problems.push(format!(
                "{}: initial dependencies must be inputs or parameters",
                d.name
            ));
        }
        let has_dependencies = !d.depends.is_empty() || !d.initial_depends.is_empty();
        if has_dependencies && !is_unknown(d) {
            problems.push(format!(
                "{}: only outputs and derivatives have dependencies",
                d.name
            ));
        }
        if let Some(state) = d.derivative_of {
            if state.len != d.var.len || d.var.kind != Kind::Real {
                problems.push(format!(
                    "{}: a derivative matches its state's length",
                    d.name
                ));
            }
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(problems.join("\n"))
    }
}

fn write_variable(w: &mut Writer<Vec<u8>>, d: &VarDef, k: usize) -> io::Result<()> {
    let name = d.element_name(k);
    let vr = (d.var.vr as usize + k).to_string();
    let desc = d.element_description(k);
    let mut sv = w
        .create_element("ScalarVariable")
        .with_attribute(("name", name.as_str()))
        .with_attribute(("valueReference", vr.as_str()))
        .with_attribute(("description", desc.as_str()))
        .with_attribute(("causality", lower(d.causality).as_str()))
        .with_attribute(("variability", lower(d.variability).as_str()));
    if let Some(init) = d.initial {
        sv = sv.with_attribute(("initial", lower(init).as_str()));
    }
    sv.write_inner_content(|w| {
        let tag = match d.var.kind {
            Kind::Real => "Real",
            Kind::Integer => "Integer",
            Kind::Boolean => "Boolean",
        };
        let mut attrs: Vec<(&str, String)> = Vec::new();
        if let Some(u) = d.unit {
            attrs.push(("unit", u.to_string()));
        }
        if let Some(state) = d.derivative_of {
            attrs.push(("derivative", index_of(state, k).to_string()));
        }
        if let Some(s) = d.start_value(k) {
            attrs.push(("start", value_text(d.var.kind, s)));
        }
        attrs.extend(bounds(d));
        let mut el = w.create_element(tag);
        for (a, v) in &attrs {
            el = el.with_attribute((*a, v.as_str()));
        }
        el.write_empty()?;
        Ok::<(), io::Error>(())
    })?;
    Ok(())
}

fn write_unknowns(
    w: &mut Writer<Vec<u8>>,
    tag: &str,
    table: &[VarDef],
    select: fn(&VarDef) -> bool,
    deps: fn(&VarDef) -> &'static [Dep],
) -> Result<(), String> {
    let mut rows = Vec::new();
    for d in table.iter().filter(|d| select(d)) {
        for k in 0..d.var.len {
            rows.push((
                index_of(d.var, k).to_string(),
                dependency_indices(d, k, deps(d))?,
            ));
        }
    }
    w.create_element(tag)
        .write_inner_content(|w| {
            for (index, dependencies) in &rows {
                let mut el = w
                    .create_element("Unknown")
                    .with_attribute(("index", index.as_str()));
                if let Some(d) = dependencies {
                    el = el.with_attribute(("dependencies", d.as_str()));
                }
                el.write_empty()?;
            }
            Ok::<(), io::Error>(())
        })
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The complete modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> Result<String, String> {
    let info: &ModelInfo = &M::INFO;
    let table = info.variables;
    check_table(table)?;
    let has_states = M::CONTINUOUS_STATES > 0;
    if state_count(table) != M::CONTINUOUS_STATES {
        return Err(format!(
            "the table declares {} state derivatives but the model has {} continuous states",
            state_count(table),
            M::CONTINUOUS_STATES
        ));
    }
    let io_err = |e: io::Error| e.to_string();
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(io_err)?;
    let generation_tool = format!("fmi-layer {}", env!("CARGO_PKG_VERSION"));
    let event_indicators = M::EVENT_INDICATORS.to_string();
    let root = w
        .create_element("fmiModelDescription")
        .with_attribute(("fmiVersion", "2.0"))
        .with_attribute(("modelName", info.model_name))
        .with_attribute(("guid", info.guid))
        .with_attribute(("description", info.description))
        .with_attribute(("author", info.author))
        .with_attribute(("version", info.version))
        .with_attribute(("generationTool", generation_tool.as_str()))
        .with_attribute(("variableNamingConvention", "structured"))
        .with_attribute(("numberOfEventIndicators", event_indicators.as_str()));
    let used_units: BTreeSet<&str> = table.iter().filter_map(|d| d.unit).collect();
    let mut structure_error = Ok(());
    root.write_inner_content(|w| {
        // The capability flags, true for both interfaces, then each interface's own.
        let common = [
            ("needsExecutionTool", "false"),
            ("canBeInstantiatedOnlyOncePerProcess", "false"),
            ("canNotUseMemoryManagementFunctions", "true"),
            ("canGetAndSetFMUstate", "true"),
            ("canSerializeFMUstate", "true"),
            ("providesDirectionalDerivative", "false"),
        ];
        let me: &[(&str, &str)] = &[("completedIntegratorStepNotNeeded", "true")];
        let cs: &[(&str, &str)] = &[
            ("canHandleVariableCommunicationStepSize", "true"),
            ("canInterpolateInputs", "false"),
            ("maxOutputDerivativeOrder", "0"),
            ("canRunAsynchronuously", "false"),
        ];
        let interfaces = [("ModelExchange", me), ("CoSimulation", cs)];
        for (tag, own) in interfaces
            .iter()
            .filter(|(t, _)| has_states || *t == "CoSimulation")
        {
            let mut el = w
                .create_element(*tag)
                .with_attribute(("modelIdentifier", info.model_identifier));
            for attr in common.iter().chain(own.iter()) {
                el = el.with_attribute(*attr);
            }
            el.write_empty()?;
        }
        write_units(w, &used_units)?;
        write_categories_experiment(w, info, "fmi2")?;
        w.create_element("ModelVariables")
            .write_inner_content(|w| {
                for d in table {
                    for k in 0..d.var.len {
                        write_variable(w, d, k)?;
                    }
                }
                Ok::<(), io::Error>(())
            })?;
        w.create_element("ModelStructure")
            .write_inner_content(|w| {
                let outputs = |d: &VarDef| d.causality == Causality::Output;
                let derivatives = |d: &VarDef| d.derivative_of.is_some();
                structure_error = write_unknowns(w, "Outputs", table, outputs, |d| d.depends)
                    .and_then(|_| {
                        if has_states {
                            write_unknowns(w, "Derivatives", table, derivatives, |d| d.depends)
                        } else {
                            Ok(())
                        }
                    })
                    .and_then(|_| {
                        write_unknowns(w, "InitialUnknowns", table, is_unknown, |d| {
                            d.initial_depends
                        })
                    });
                Ok::<(), io::Error>(())
            })?;
        Ok::<(), io::Error>(())
    })
    .map_err(io_err)?;
    structure_error?;
    String::from_utf8(w.into_inner()).map_err(|e| e.to_string())
}

/// UnitDefinitions, alike in both editions.
pub(crate) fn write_units(w: &mut Writer<Vec<u8>>, used_units: &BTreeSet<&str>) -> io::Result<()> {
    w.create_element("UnitDefinitions")
        .write_inner_content(|w| {
            for name in used_units {
                let exps = units::lookup(name).expect("checked");
                w.create_element("Unit")
                    .with_attribute(("name", *name))
                    .write_inner_content(|w| {
                        let mut base = w.create_element("BaseUnit");
                        let texts: Vec<(usize, String)> = exps
                            .iter()
                            .enumerate()
                            .filter(|(_, e)| **e != 0)
                            .map(|(i, e)| (i, e.to_string()))
                            .collect();
                        for (i, e) in &texts {
                            base = base.with_attribute((units::BASE_NAMES[*i], e.as_str()));
                        }
                        base.write_empty()?;
                        Ok::<(), io::Error>(())
                    })?;
            }
            Ok::<(), io::Error>(())
        })?;
    Ok(())
}

/// LogCategories and DefaultExperiment, alike in both editions (`edition` names the status
/// codes in the categories' descriptions).
pub(crate) fn write_categories_experiment(
    w: &mut Writer<Vec<u8>>,
    info: &ModelInfo,
    edition: &str,
) -> io::Result<()> {
    w.create_element("LogCategories").write_inner_content(|w| {
        for (name, description) in CATEGORIES {
            w.create_element("Category")
                .with_attribute(("name", *name))
                .with_attribute(("description", description.replace("fmi2", edition).as_str()))
                .write_empty()?;
        }
        Ok::<(), io::Error>(())
    })?;
    let de = &info.default_experiment;
    w.create_element("DefaultExperiment")
        .with_attribute(("startTime", fmt_real(de.start_time).as_str()))
        .with_attribute(("stopTime", fmt_real(de.stop_time).as_str()))
        .with_attribute(("stepSize", fmt_real(de.step_size).as_str()))
        .write_empty()?;
    Ok(())
}
