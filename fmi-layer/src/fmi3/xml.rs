//! The FMI 3.0 modelDescription.xml, written from the same [`ModelInfo`] and variable table as
//! the FMI 2.0 one ([`crate::fmi2::xml`], whose table checks it shares).
//!
//! Differences from FMI 2.0: a vector is one array variable (`<Float64 …><Dimension start="3"/>`,
//! its start values a list), value references are per variable ([`array_vr`]), `time` is the
//! independent variable (vr 0), Integer is Int32, dependencies name value references, and a
//! sampled model has its input Clock and a ScheduledExecution interface ([`Model::SAMPLE_PERIOD`]).

use crate::fmi2::xml::{
    bounds, check_table, is_unknown, lower, state_count, value_text, write_categories_experiment,
    write_units,
};
use crate::instance::Instance;
use crate::model::{Model, ModelInfo};
use crate::variables::{array_vr, Causality, Dep, Kind, VarDef, TIME_VR};
use quick_xml::events::{BytesDecl, Event};
use quick_xml::Writer;
use std::collections::BTreeSet;
use std::io;

/// The name of the sample clock of a sampled model.
pub const SAMPLE_CLOCK: &str = "sample_clock";

/// A description for the whole array: the table's `{k}` (the element number) becomes `k`, or
/// `_k` after a letter ("theta{k}" reads "theta_k").
fn array_description(d: &VarDef) -> String {
    if d.var.len == 1 {
        return d.element_description(0);
    }
    let mut out = String::new();
    for (i, part) in d.description.split("{k}").enumerate() {
        if i > 0 {
            let after_letter = out.chars().last().is_some_and(char::is_alphanumeric);
            out.push_str(if after_letter { "_k" } else { "k" });
        }
        out.push_str(part);
    }
    out
}

/// The value references a variable depends on, or `None` to leave the attribute out.
fn dependencies(deps: &[Dep]) -> Option<String> {
    let mut set = BTreeSet::new();
    for dep in deps {
        match *dep {
            Dep::AllKnowns => return None,
            Dep::Same(v) | Dep::All(v) => {
                set.insert(array_vr(v));
            }
        }
    }
    Some(set.iter().map(u32::to_string).collect::<Vec<_>>().join(" "))
}

fn start_text(d: &VarDef) -> Option<String> {
    let values: Option<Vec<String>> = (0..d.var.len)
        .map(|k| d.start_value(k).map(|s| value_text(d.var.kind, s)))
        .collect();
    values.map(|v| v.join(" "))
}

fn write_variable(w: &mut Writer<Vec<u8>>, d: &VarDef) -> io::Result<()> {
    let vr = array_vr(d.var).to_string();
    let description = array_description(d);
    let mut attrs: Vec<(&str, String)> = vec![
        ("name", d.name.to_string()),
        ("valueReference", vr),
        ("description", description),
        ("causality", lower(d.causality)),
        ("variability", lower(d.variability)),
    ];
    if let Some(init) = d.initial {
        attrs.push(("initial", lower(init)));
    }
    if let Some(s) = start_text(d) {
        attrs.push(("start", s));
    }
    if let Some(u) = d.unit {
        attrs.push(("declaredType", u.to_string()));
    }
    if let Some(state) = d.derivative_of {
        attrs.push(("derivative", array_vr(state).to_string()));
    }
    attrs.extend(bounds(d));
    let mut el = w.create_element(d.var.kind.fmi3_name());
    for (a, v) in &attrs {
        el = el.with_attribute((*a, v.as_str()));
    }
    if d.var.len == 1 {
        el.write_empty()?;
    } else {
        let len = d.var.len.to_string();
        el.write_inner_content(|w| {
            w.create_element("Dimension")
                .with_attribute(("start", len.as_str()))
                .write_empty()?;
            Ok::<(), io::Error>(())
        })?;
    }
    Ok(())
}

fn write_unknowns(
    w: &mut Writer<Vec<u8>>,
    tag: &str,
    table: &[VarDef],
    select: fn(&VarDef) -> bool,
    deps: fn(&VarDef) -> &'static [Dep],
) -> io::Result<()> {
    for d in table.iter().filter(|d| select(d)) {
        let vr = array_vr(d.var).to_string();
        let mut el = w
            .create_element(tag)
            .with_attribute(("valueReference", vr.as_str()));
        let list = dependencies(deps(d));
        if let Some(list) = &list {
            el = el.with_attribute(("dependencies", list.as_str()));
        }
        el.write_empty()?;
    }
    Ok(())
}

/// The complete FMI 3.0 modelDescription.xml of `M`.
pub fn model_description<M: Model>() -> Result<String, String> {
    let info: &ModelInfo = &M::INFO;
    let table = info.variables;
    check_table(table)?;
    if state_count(table) != M::CONTINUOUS_STATES {
        return Err(format!(
            "the table declares {} state derivatives but the model has {} continuous states",
            state_count(table),
            M::CONTINUOUS_STATES
        ));
    }
    if let Some(d) = table
        .iter()
        .find(|d| d.unit.is_some() && d.var.kind != Kind::Real)
    {
        return Err(format!("{}: only Real variables have units here", d.name));
    }
    if let Some(period) = M::SAMPLE_PERIOD {
        let d = &table[period.index];
        if d.causality != Causality::Parameter || d.var.kind != Kind::Real || d.var.len != 1 {
            return Err(format!(
                "{}: the sample period must be a scalar Real parameter",
                d.name
            ));
        }
    }
    let has_states = M::CONTINUOUS_STATES > 0;
    let io_err = |e: io::Error| e.to_string();
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(io_err)?;
    let generation_tool = format!("fmi-layer {}", env!("CARGO_PKG_VERSION"));
    let root = w
        .create_element("fmiModelDescription")
        .with_attribute(("fmiVersion", "3.0"))
        .with_attribute(("modelName", info.model_name))
        .with_attribute(("instantiationToken", info.instantiation_token))
        .with_attribute(("description", info.description))
        .with_attribute(("author", info.author))
        .with_attribute(("version", info.version))
        .with_attribute(("generationTool", generation_tool.as_str()))
        .with_attribute(("variableNamingConvention", "structured"));
    let used_units: BTreeSet<&str> = table.iter().filter_map(|d| d.unit).collect();
    root.write_inner_content(|w| {
        let common = [
            ("modelIdentifier", info.model_identifier),
            ("canBeInstantiatedOnlyOncePerProcess", "false"),
            ("canGetAndSetFMUState", "true"),
            ("canSerializeFMUState", "true"),
            ("providesDirectionalDerivatives", "false"),
            ("providesAdjointDerivatives", "false"),
        ];
        let with = |w: &mut Writer<Vec<u8>>, tag: &str, own: &[(&str, &str)]| {
            let mut el = w.create_element(tag);
            for attr in common.iter().chain(own) {
                el = el.with_attribute(*attr);
            }
            el.write_empty().map(|_| ())
        };
        if has_states {
            with(w, "ModelExchange", &[("needsCompletedIntegratorStep", "false")])?;
        }
        with(
            w,
            "CoSimulation",
            &[
                ("canHandleVariableCommunicationStepSize", "true"),
                ("hasEventMode", "true"),
                ("providesIntermediateUpdate", "false"),
                ("canReturnEarlyAfterIntermediateUpdate", "false"),
                ("maxOutputDerivativeOrder", "0"),
            ],
        )?;
        if M::SAMPLE_PERIOD.is_some() {
            with(w, "ScheduledExecution", &[])?;
        }
        write_units(w, &used_units)?;
        // Units through declared types, one per unit and named after it, as the Reference FMUs
        // do (importers such as rust-fmi's fmi-schema 0.8 take no `unit` on a variable).
        if !used_units.is_empty() {
            w.create_element("TypeDefinitions")
                .write_inner_content(|w| {
                    for unit in &used_units {
                        w.create_element("Float64Type")
                            .with_attribute(("name", *unit))
                            .with_attribute(("unit", *unit))
                            .write_empty()?;
                    }
                    Ok::<(), io::Error>(())
                })?;
        }
        write_categories_experiment(w, info, "fmi3")?;
        w.create_element("ModelVariables")
            .write_inner_content(|w| {
                let time_vr = TIME_VR.to_string();
                w.create_element("Float64")
                    .with_attribute(("name", "time"))
                    .with_attribute(("valueReference", time_vr.as_str()))
                    .with_attribute(("description", "Simulation time"))
                    .with_attribute(("causality", "independent"))
                    .with_attribute(("variability", "continuous"))
                    .write_empty()?;
                for d in table {
                    write_variable(w, d)?;
                }
                if let Some(period) = M::SAMPLE_PERIOD {
                    let vr = Instance::<M>::sample_clock_vr().to_string();
                    let description = format!(
                        "The sample clock: periodic, its interval the parameter {} from the start time on",
                        table[period.index].name
                    );
                    w.create_element("Clock")
                        .with_attribute(("name", SAMPLE_CLOCK))
                        .with_attribute(("valueReference", vr.as_str()))
                        .with_attribute(("description", description.as_str()))
                        .with_attribute(("causality", "input"))
                        .with_attribute(("variability", "discrete"))
                        .with_attribute(("intervalVariability", "fixed"))
                        .with_attribute(("priority", "0"))
                        .write_empty()?;
                }
                Ok::<(), io::Error>(())
            })?;
        w.create_element("ModelStructure")
            .write_inner_content(|w| {
                let outputs = |d: &VarDef| d.causality == Causality::Output;
                let derivatives = |d: &VarDef| d.derivative_of.is_some();
                write_unknowns(w, "Output", table, outputs, |d| d.depends)?;
                write_unknowns(w, "ContinuousStateDerivative", table, derivatives, |d| d.depends)?;
                write_unknowns(w, "InitialUnknown", table, is_unknown, |d| d.initial_depends)?;
                Ok::<(), io::Error>(())
            })?;
        Ok::<(), io::Error>(())
    })
    .map_err(io_err)?;
    String::from_utf8(w.into_inner()).map_err(|e| e.to_string())
}
