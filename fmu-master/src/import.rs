//! The importer facade: an FMU loaded by path on the rust-fmi importer (FMI 2.0 or 3.0,
//! Co-Simulation or Model Exchange), its variables by docs/interface.md's element names, values
//! set and read by name, rows of outputs read for recording. Nothing in it knows the arm: the
//! coupling (src/coupling.rs) is built on it.

use crate::me;
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{
    CoSimulation as _, Common as _, InstanceCS as Instance2, InstanceME as Instance2Me,
};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::{InstanceCS as Instance3, InstanceME as Instance3Me};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _, ModelExchange as _};
use fmi::schema::fmi3::{AbstractVariableTrait, ArrayableVariableTrait, Variable};
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::path::Path;

/// One element of a variable as docs/interface.md names it (`q[2]`, `actuator_mode`): its value
/// reference and type and, in FMI 3.0, where it is in its array (FMI 2.0: element 0 of 1).
#[derive(Clone, Debug)]
pub struct Element {
    pub vr: u32,
    pub kind: &'static str,
    pub index: usize,
    pub size: usize,
    /// "input", "output", "parameter" or "other".
    pub causality: &'static str,
    /// Discrete variability (a non-Real variable is discrete by the standard): an input so may be
    /// set in Model Exchange's Event Mode only.
    pub discrete: bool,
}

/// The variables' elements by name.
pub type Variables = HashMap<String, Element>;

/// The importer of either edition, kept to make fresh instances.
enum Import {
    Fmi2(Fmi2Import),
    Fmi3(Fmi3Import),
}

/// An instance of either edition: Co-Simulation (FMI 3.0 without Event Mode) or Model Exchange.
/// One per FMU, made at instantiation and never moved on the hot path, so its size does not
/// matter.
#[allow(clippy::large_enum_variant)]
enum Instance {
    Fmi2(Instance2),
    Fmi3(Instance3),
    Fmi2Me(Instance2Me),
    Fmi3Me(Instance3Me),
}

/// `$fmi2` with `$i` an FMI 2.0 instance of either interface, `$fmi3` with an FMI 3.0 one.
macro_rules! editions {
    ($instance:expr, $i:ident => $fmi2:expr, $fmi3:expr) => {
        match $instance {
            Instance::Fmi2($i) => $fmi2,
            Instance::Fmi2Me($i) => $fmi2,
            Instance::Fmi3($i) => $fmi3,
            Instance::Fmi3Me($i) => $fmi3,
        }
    };
}

/// Which of its interfaces an FMU runs through.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Interface {
    /// Co-Simulation where the FMU offers it, else Model Exchange.
    #[default]
    Auto,
    CoSimulation,
    ModelExchange,
}

/// The tolerance of a Model Exchange plant's integration unless the setup gives one (ArmPlant's
/// `rel_tol` default).
pub const DEFAULT_REL_TOL: f64 = 1e-9;

/// The values of a list of elements, read or set in one call: the distinct value references
/// (FMI 3.0: whole arrays), how many values they hold, and which of them each element is.
pub struct Selection {
    vrs: Vec<u32>,
    picks: Vec<usize>,
    /// The picks are 0, 1, …: the values are the elements themselves.
    whole: bool,
    reals: Vec<f64>,
    integers: Vec<i32>,
    booleans: Vec<bool>,
}

impl Selection {
    pub fn len(&self) -> usize {
        self.picks.len()
    }

    pub fn is_empty(&self) -> bool {
        self.picks.is_empty()
    }
}

/// A call's result with the importer's error as text (the editions' error types differ).
fn text<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), String> {
    r.map(|_| ()).map_err(|e| e.to_string())
}

/// An instantiated FMU with its variables by name.
pub struct Fmu {
    pub name: String,
    /// modelDescription.xml's modelName, for messages.
    pub model: String,
    import: Import,
    instance: Instance,
    /// CoSimulation or ModelExchange (never Auto).
    interface: Interface,
    /// The Model Exchange integration's tolerance.
    rel_tol: f64,
    /// The Model Exchange run, from initialization on.
    me: Option<me::Run>,
    variables: Variables,
    /// The variables as modelDescription.xml lists them (FMI 3.0 arrays by their own names), with
    /// their causality.
    pub described: Vec<(String, &'static str)>,
    /// The units declared on Real variables (FMI 2.0: the `unit` attribute or the declared type's;
    /// FMI 3.0: Float64 and its Float64Type), by variable name.
    units: HashMap<String, String>,
    /// The outputs by element name in modelDescription order: what a row of the CSV records.
    pub outputs: Vec<String>,
}

/// Reads a list of variables of mixed types into one row of floats, one get call per type.
pub struct Recorder {
    groups: Vec<(&'static str, Selection, Vec<usize>)>,
}

impl Recorder {
    pub fn new(fmu: &Fmu, names: &[String]) -> Result<Self, String> {
        let mut by_kind: Vec<(&'static str, Vec<String>, Vec<usize>)> = Vec::new();
        for (pos, name) in names.iter().enumerate() {
            let kind = fmu.element_or_error(name)?.kind;
            if !matches!(kind, "Real" | "Integer" | "Boolean") {
                return Err(format!(
                    "{}: cannot record {name}, a {kind} variable",
                    fmu.name
                ));
            }
            match by_kind.iter_mut().find(|g| g.0 == kind) {
                Some(g) => {
                    g.1.push(name.clone());
                    g.2.push(pos);
                }
                None => by_kind.push((kind, vec![name.clone()], vec![pos])),
            }
        }
        let groups = by_kind
            .into_iter()
            .map(|(kind, names, positions)| Ok((kind, fmu.select(&names)?, positions)))
            .collect::<Result<_, String>>()?;
        Ok(Recorder { groups })
    }

    pub fn read(&mut self, fmu: &mut Fmu, row: &mut [f64]) -> Result<(), String> {
        for (kind, selection, positions) in &mut self.groups {
            fmu.read(kind, selection)?;
            for (k, &p) in positions.iter().enumerate() {
                let at = selection.picks[k];
                row[p] = match *kind {
                    "Real" => selection.reals[at],
                    "Integer" => selection.integers[at] as f64,
                    _ => selection.booleans[at] as u8 as f64,
                };
            }
        }
        Ok(())
    }
}

/// The platform folders of the binaries this master loads (FMI 2.0 §2.3, FMI 3.0 §2.5).
const PLATFORMS: [&str; 2] = ["binaries/linux64/", "binaries/x86_64-linux/"];

/// Unpacks the FMU at `path` into a temporary folder, all but the other platforms' binaries
/// (fmi::import extracts every file, and the Windows DLLs tripled the time a run spends
/// unzipping), and imports it from there with the importer of its edition. Also returns the
/// text of its modelDescription.xml.
fn import(path: &Path) -> Result<(Import, String), String> {
    let fail = |e: &dyn std::fmt::Display| format!("cannot load {}: {e}", path.display());
    let file = std::fs::File::open(path).map_err(|e| fail(&e))?;
    let mut archive = zip::ZipArchive::new(file).map_err(|e| fail(&e))?;
    let dir = tempfile::Builder::new()
        .prefix("arm-master")
        .tempdir()
        .map_err(|e| fail(&e))?;
    for k in 0..archive.len() {
        let mut entry = archive.by_index(k).map_err(|e| fail(&e))?;
        let name = entry.name().map_err(|e| fail(&e))?.into_owned();
        let Some(relative) = entry.enclosed_name() else {
            return Err(fail(&format!("the entry {name} leaves the archive")));
        };
        let foreign =
            name.starts_with("binaries/") && !PLATFORMS.iter().any(|p| name.starts_with(p));
        if entry.is_dir() || foreign {
            continue;
        }
        let target = dir.path().join(relative);
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(|e| fail(&e))?;
        }
        let mut out = std::fs::File::create(&target).map_err(|e| fail(&e))?;
        std::io::copy(&mut entry, &mut out).map_err(|e| fail(&e))?;
    }
    let xml =
        std::fs::read_to_string(dir.path().join("modelDescription.xml")).map_err(|e| fail(&e))?;
    use fmi::schema::minimal::MinModelDescription;
    use fmi::schema::traits::FmiModelDescription;
    let version = MinModelDescription::deserialize(&xml)
        .map_err(|e| fail(&e))?
        .fmi_version;
    if version.starts_with("3.") {
        // fmi-schema 0.8 spells the BaseUnit attributes A and K of the FMI 3.0 schema "a" and "k"
        // and refuses the standard's; this master uses no units, so it parses the description
        // without them.
        let parsed = without_element(&xml, "UnitDefinitions");
        Fmi3Import::new(dir, &parsed)
            .map(|i| (Import::Fmi3(i), xml))
            .map_err(|e| fail(&e))
    } else {
        Fmi2Import::new(dir, &xml)
            .map(|i| (Import::Fmi2(i), xml.clone()))
            .map_err(|e| fail(&e))
    }
}

/// The units a modelDescription.xml of either edition declares on its Real variables, by
/// variable name: FMI 2.0 `<ScalarVariable><Real unit=… declaredType=…>` with `<SimpleType><Real
/// unit=…>`, FMI 3.0 `<Float64 unit=… declaredType=…>` with `<Float64Type unit=…>` (fmi-schema
/// 0.8 exposes neither the FMI 2.0 variable's own unit nor FMI 3.0's, hence quick-xml).
fn declared_units(xml: &str) -> Result<HashMap<String, String>, String> {
    use quick_xml::events::{BytesStart, Event};
    let bad = |e: &dyn std::fmt::Display| format!("modelDescription.xml: {e}");
    let attribute = |e: &BytesStart, name: &str| -> Result<Option<String>, String> {
        for a in e.attributes() {
            let a = a.map_err(|x| bad(&x))?;
            if a.key.as_ref() == name {
                return Ok(Some(
                    a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .map_err(|x| bad(&x))?
                        .into_owned(),
                ));
            }
        }
        Ok(None)
    };
    let mut reader = quick_xml::Reader::from_str(xml);
    // Declared types' units; variables with their own unit and declared type.
    let mut types: HashMap<String, String> = HashMap::new();
    let mut variables: Vec<(String, Option<String>, Option<String>)> = Vec::new();
    let (mut simple_type, mut scalar): (Option<String>, Option<String>) = (None, None);
    loop {
        let event = reader.read_event().map_err(|e| bad(&e))?;
        let (e, open) = match &event {
            Event::Start(e) => (e, true),
            Event::Empty(e) => (e, false),
            Event::End(e) => {
                match e.local_name().as_ref() {
                    "SimpleType" => simple_type = None,
                    "ScalarVariable" => scalar = None,
                    _ => {}
                }
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        match e.local_name().as_ref() {
            "SimpleType" if open => simple_type = attribute(e, "name")?,
            "ScalarVariable" if open => scalar = attribute(e, "name")?,
            "Real" => match (&scalar, &simple_type) {
                (Some(v), _) => variables.push((
                    v.clone(),
                    attribute(e, "unit")?,
                    attribute(e, "declaredType")?,
                )),
                (None, Some(t)) => {
                    if let Some(u) = attribute(e, "unit")? {
                        types.insert(t.clone(), u);
                    }
                }
                _ => {}
            },
            "Float64Type" | "Float32Type" => {
                if let (Some(t), Some(u)) = (attribute(e, "name")?, attribute(e, "unit")?) {
                    types.insert(t, u);
                }
            }
            "Float64" | "Float32" => {
                if let Some(v) = attribute(e, "name")? {
                    variables.push((v, attribute(e, "unit")?, attribute(e, "declaredType")?));
                }
            }
            _ => {}
        }
    }
    Ok(variables
        .into_iter()
        .filter_map(|(v, unit, declared)| {
            unit.or_else(|| declared.and_then(|t| types.get(&t).cloned()))
                .map(|u| (v, u))
        })
        .collect())
}

/// `xml` without its first `<tag>…</tag>` element, if it has one.
fn without_element(xml: &str, tag: &str) -> String {
    let (open, close) = (format!("<{tag}>"), format!("</{tag}>"));
    match (xml.find(&open), xml.find(&close)) {
        (Some(a), Some(b)) if a < b => format!("{}{}", &xml[..a], &xml[b + close.len()..]),
        _ => xml.to_string(),
    }
}

/// Why a Model Exchange plant with event indicators is refused.
fn with_event_indicators(model: &str, n: usize) -> String {
    format!(
        "{model} has {n} event indicators: arm-master's Model Exchange integration does not \
         locate state events, so it refuses such a plant (use its Co-Simulation interface if it \
         has one)"
    )
}

/// The elements and outputs of an FMI 2.0 description, and its variables with their causality.
fn fmi2_variables(import: &Fmi2Import) -> (Variables, Vec<String>, Vec<(String, &'static str)>) {
    use fmi::schema::fmi2::{Causality, ScalarVariableElement as E};
    let all = &import.model_description().model_variables.variables;
    let causality = |c: &Causality| match c {
        Causality::Input => "input",
        Causality::Output => "output",
        Causality::Parameter => "parameter",
        _ => "other",
    };
    let variables = all
        .iter()
        .map(|v| {
            let kind = match v.elem {
                E::Real { .. } => "Real",
                E::Integer { .. } | E::Enumeration => "Integer",
                E::Boolean { .. } => "Boolean",
                E::String => "String",
            };
            let element = Element {
                vr: v.value_reference,
                kind,
                index: 0,
                size: 1,
                causality: causality(&v.causality),
                discrete: kind != "Real"
                    || v.variability == Some(fmi::schema::fmi2::Variability::Discrete),
            };
            (v.name.clone(), element)
        })
        .collect();
    let outputs = all
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.name.clone())
        .collect();
    let described = all
        .iter()
        .map(|v| (v.name.clone(), causality(&v.causality)))
        .collect();
    (variables, outputs, described)
}

/// The elements (`q[1]` … `q[3]` of an array `q`, and the arrays by their own names) and the
/// outputs by element of an FMI 3.0 description, and its variables with their causality.
type Described = (Variables, Vec<String>, Vec<(String, &'static str)>);

fn fmi3_variables(import: &Fmi3Import) -> Result<Described, String> {
    use fmi::schema::fmi3::Causality;
    let mut variables = Variables::new();
    let mut outputs = Vec::new();
    let mut described = Vec::new();
    for v in &import.model_description().model_variables.variables {
        let (var, kind, dims): (&dyn AbstractVariableTrait, _, _) = match v {
            Variable::Float64(x) => (x, "Real", x.dimensions()),
            Variable::Int32(x) => (x, "Integer", x.dimensions()),
            Variable::Boolean(x) => (x, "Boolean", x.dimensions()),
            Variable::Clock(x) => (x, "Clock", &[][..]),
            other => return Err(format!("a {:?} variable: not a type of these FMUs", other)),
        };
        let size = match dims {
            [] => 1,
            [d] => d.as_fixed().ok_or("an array of variable size")? as usize,
            _ => return Err(format!("{}: a matrix, not a vector", var.name())),
        };
        let vr = var.value_reference();
        let causality = match var.causality() {
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Parameter => "parameter",
            _ => "other",
        };
        described.push((var.name().to_string(), causality));
        let discrete = !kind.starts_with("Real")
            || var.variability() == fmi::schema::fmi3::Variability::Discrete;
        let elements: Vec<String> = if dims.is_empty() {
            vec![var.name().to_string()]
        } else {
            (1..=size).map(|k| format!("{}[{k}]", var.name())).collect()
        };
        if var.causality() == fmi::schema::fmi3::Causality::Output {
            outputs.extend(elements.iter().cloned());
        }
        for (index, element) in elements.into_iter().enumerate() {
            variables.insert(
                element,
                Element {
                    vr,
                    kind,
                    index,
                    size,
                    causality,
                    discrete,
                },
            );
        }
        variables.insert(
            var.name().to_string(),
            Element {
                vr,
                kind,
                index: 0,
                size,
                causality,
                discrete,
            },
        );
    }
    Ok((variables, outputs, described))
}

impl Fmu {
    /// Loads the FMU at `path` (either edition) and instantiates it for Co-Simulation as `name`.
    pub fn open(path: &Path, name: &str) -> Result<Fmu, String> {
        Self::open_as(path, name, Interface::CoSimulation, DEFAULT_REL_TOL)
    }

    /// Loads the FMU at `path` (either edition) and instantiates it as `name` through
    /// `interface` (Auto: Co-Simulation where it has it, else Model Exchange). An interface the
    /// FMU does not offer is an error that says which it offers. A Model Exchange instance is
    /// integrated at `rel_tol` (src/me.rs); FMI 2.0 Model Exchange with event indicators is
    /// refused (state events are not located).
    pub fn open_as(
        path: &Path,
        name: &str,
        interface: Interface,
        rel_tol: f64,
    ) -> Result<Fmu, String> {
        let (import, xml) = import(path)?;
        let at = |e: String| format!("{}: {e}", path.display());
        let (variables, outputs, described) = match &import {
            Import::Fmi2(i) => fmi2_variables(i),
            Import::Fmi3(i) => fmi3_variables(i).map_err(at)?,
        };
        let (model, cs, me, indicators) = match &import {
            Import::Fmi2(i) => {
                let md = i.model_description();
                let (cs, me) = (md.co_simulation.is_some(), md.model_exchange.is_some());
                (md.model_name.clone(), cs, me, md.num_event_indicators())
            }
            Import::Fmi3(i) => {
                let md = i.model_description();
                let (cs, me) = (md.co_simulation.is_some(), md.model_exchange.is_some());
                (md.model_name.clone(), cs, me, 0)
            }
        };
        let offers = match (cs, me) {
            (true, true) => "Co-Simulation and Model Exchange",
            (true, false) => "only Co-Simulation",
            (false, true) => "only Model Exchange",
            (false, false) => "neither Co-Simulation nor Model Exchange",
        };
        // The plant's interface is arm-master's option.
        let refused = |asked: &str, flag: &str| {
            let flag = if name == "plant" {
                format!(" (--plant-interface {flag})")
            } else {
                String::new()
            };
            at(format!(
                "{asked} asked for{flag}, but {model} offers {offers}"
            ))
        };
        let interface = match interface {
            Interface::Auto if cs => Interface::CoSimulation,
            Interface::Auto if me => Interface::ModelExchange,
            Interface::Auto => return Err(at(format!("{model} offers {offers}"))),
            Interface::CoSimulation if !cs => return Err(refused("Co-Simulation", "cs")),
            Interface::ModelExchange if !me => return Err(refused("Model Exchange", "me")),
            chosen => chosen,
        };
        if interface == Interface::ModelExchange && indicators > 0 {
            return Err(at(with_event_indicators(&model, indicators)));
        }
        let units = declared_units(&xml).map_err(at)?;
        let instance = Self::instantiate(&import, name, interface)?;
        Ok(Fmu {
            name: name.into(),
            model,
            import,
            instance,
            interface,
            rel_tol,
            me: None,
            variables,
            described,
            units,
            outputs,
        })
    }

    /// The unit declared on a variable or element (`q[2]`: FMI 3.0's array `q`).
    pub fn unit(&self, name: &str) -> Option<&str> {
        let array = || {
            name.rsplit_once('[')
                .filter(|_| self.edition() == 3)
                .map(|(base, _)| base)
        };
        self.units
            .get(name)
            .or_else(|| array().and_then(|base| self.units.get(base)))
            .map(|s| s.as_str())
    }

    /// Co-Simulation or Model Exchange.
    pub fn interface(&self) -> Interface {
        self.interface
    }

    /// The FMI edition: 2 or 3.
    pub fn edition(&self) -> u32 {
        match self.import {
            Import::Fmi2(_) => 2,
            Import::Fmi3(_) => 3,
        }
    }

    fn instantiate(import: &Import, name: &str, interface: Interface) -> Result<Instance, String> {
        let fail = |e: &dyn std::fmt::Display| format!("instantiate {name}: {e}");
        let me = interface == Interface::ModelExchange;
        match import {
            Import::Fmi2(i) if me => i
                .instantiate_me(name, false, true)
                .map(Instance::Fmi2Me)
                .map_err(|e| fail(&e)),
            Import::Fmi3(i) if me => i
                .instantiate_me(name, false, true)
                .map(Instance::Fmi3Me)
                .map_err(|e| fail(&e)),
            Import::Fmi2(i) => i
                .instantiate_cs(name, false, true)
                .map(Instance::Fmi2)
                .map_err(|e| fail(&e)),
            Import::Fmi3(i) => i
                .instantiate_cs(name, false, true, false, false, &[])
                .map(Instance::Fmi3)
                .map_err(|e| fail(&e)),
        }
    }

    /// Replaces the instance by a fresh one (not yet initialized).
    pub fn reinstantiate(&mut self) -> Result<(), String> {
        self.me = None;
        self.instance = Self::instantiate(&self.import, &self.name, self.interface)?;
        Ok(())
    }

    /// The experiment from t = 0, the parameters by name, and the initialization. In Model
    /// Exchange the tolerance is the integration's, and the run starts (src/me.rs: the event
    /// iteration, Continuous-Time Mode, the initial states).
    pub fn initialize(&mut self, params: &[(String, String)]) -> Result<(), String> {
        let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
        let tolerance = self.rel_tol;
        match &mut self.instance {
            Instance::Fmi2(i) => {
                i.setup_experiment(None, 0.0, None)
                    .map_err(|e| fail("setup", &e))?;
            }
            Instance::Fmi2Me(i) => {
                i.setup_experiment(Some(tolerance), 0.0, None)
                    .map_err(|e| fail("setup", &e))?;
            }
            _ => {}
        }
        for (n, v) in params {
            self.set(n, v)?;
        }
        let name = self.name.clone();
        let entered = match &mut self.instance {
            Instance::Fmi2(i) => text(i.enter_initialization_mode()),
            Instance::Fmi2Me(i) => text(i.enter_initialization_mode()),
            Instance::Fmi3(i) => text(i.enter_initialization_mode(None, 0.0, None)),
            Instance::Fmi3Me(i) => text(i.enter_initialization_mode(Some(tolerance), 0.0, None)),
        };
        entered.map_err(|e| fail(&name, &e))?;
        let exited = editions!(&mut self.instance, i =>
            text(i.exit_initialization_mode()),
            text(i.exit_initialization_mode()));
        exited.map_err(|e| fail(&format!("{name} (check the log above)"), &e))?;
        let states = match &self.import {
            Import::Fmi2(i) => i.model_description().num_states(),
            Import::Fmi3(_) => 0,
        };
        let me_fail = |e: String| format!("{name} (Model Exchange) at t = 0: {e}");
        self.me = match &mut self.instance {
            Instance::Fmi2Me(i) => Some(me::Run::start(i, states, tolerance).map_err(me_fail)?),
            Instance::Fmi3Me(i) => {
                let count = |r: Result<usize, fmi::fmi3::Fmi3Error>, what: &str| {
                    r.map_err(|e| me_fail(format!("fmi3GetNumberOf{what}: {e}")))
                };
                let indicators = count(i.get_number_of_event_indicators(), "EventIndicators")?;
                if indicators > 0 {
                    return Err(me_fail(with_event_indicators(&self.model, indicators)));
                }
                let states = count(i.get_number_of_continuous_states(), "ContinuousStates")?;
                Some(me::Run::start(i, states, tolerance).map_err(me_fail)?)
            }
            _ => None,
        };
        Ok(())
    }

    pub fn has(&self, name: &str) -> bool {
        self.variables.contains_key(name)
    }

    /// The element `name` (`q[2]`, or a scalar), if the FMU has it.
    pub fn element(&self, name: &str) -> Option<&Element> {
        self.variables.get(name)
    }

    fn element_or_error(&self, name: &str) -> Result<&Element, String> {
        self.variables
            .get(name)
            .ok_or_else(|| format!("{} has no variable '{name}'", self.name))
    }

    /// The selection of `names`, to read or set them in one call each time.
    pub fn select(&self, names: &[String]) -> Result<Selection, String> {
        let mut vrs: Vec<u32> = Vec::new();
        let mut offsets: Vec<usize> = Vec::new();
        let mut n = 0;
        let mut picks = Vec::with_capacity(names.len());
        for name in names {
            let e = self.element_or_error(name)?;
            let at = match vrs.iter().position(|&vr| vr == e.vr) {
                Some(j) => offsets[j],
                None => {
                    vrs.push(e.vr);
                    offsets.push(n);
                    n += e.size;
                    n - e.size
                }
            };
            picks.push(at + e.index);
        }
        let whole = picks.len() == n && picks.iter().enumerate().all(|(k, &p)| k == p);
        Ok(Selection {
            vrs,
            picks,
            whole,
            reals: vec![0.0; n],
            integers: vec![0; n],
            booleans: vec![false; n],
        })
    }

    /// Reads the values of a selection of `kind` into its buffer.
    fn read(&mut self, kind: &str, s: &mut Selection) -> Result<(), String> {
        let fail = |e: &dyn std::fmt::Display| format!("{} get: {e}", self.name);
        match kind {
            "Real" => editions!(&mut self.instance, i =>
                text(i.get_real(&s.vrs, &mut s.reals)),
                text(i.get_float64(&s.vrs, &mut s.reals))),
            "Integer" => editions!(&mut self.instance, i =>
                text(i.get_integer(&s.vrs, &mut s.integers)),
                text(i.get_int32(&s.vrs, &mut s.integers))),
            _ => editions!(&mut self.instance, i => {
                // fmi2Boolean is an int: read into the integer buffer, then convert.
                let r = text(i.get_boolean(&s.vrs, &mut s.integers));
                s.booleans
                    .iter_mut()
                    .zip(&s.integers)
                    .for_each(|(o, &x)| *o = x != 0);
                r
            }, text(i.get_boolean(&s.vrs, &mut s.booleans))),
        }
        .map_err(|e| fail(&e))
    }

    /// The Real values of a selection into `out` (one value per selected element).
    pub fn get_reals(&mut self, s: &mut Selection, out: &mut [f64]) -> Result<(), String> {
        self.read("Real", s)?;
        if s.whole {
            out.copy_from_slice(&s.reals);
        } else {
            out.iter_mut()
                .zip(&s.picks)
                .for_each(|(o, &p)| *o = s.reals[p]);
        }
        Ok(())
    }

    /// Sets the Real values of a selection of whole arrays (in FMI 3.0) from `values`.
    pub fn set_reals(&mut self, s: &Selection, values: &[f64]) -> Result<(), String> {
        if !s.whole {
            return Err(format!(
                "{}: a set must cover whole arrays, in order",
                self.name
            ));
        }
        let fail = |e: &dyn std::fmt::Display| format!("{} set: {e}", self.name);
        editions!(&mut self.instance, i =>
            text(i.set_real(&s.vrs, values)),
            text(i.set_float64(&s.vrs, values)))
        .map_err(|e| fail(&e))
    }

    /// fmi2DoStep or fmi3DoStep(t, h); in Model Exchange the integration from t to t + h with
    /// the inputs held (src/me.rs).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        let fail = |e: &dyn std::fmt::Display| format!("{} doStep at t = {t}: {e}", self.name);
        let me_fail = |e: String| format!("{} (Model Exchange) from t = {t}: {e}", self.name);
        let not_started = || format!("{}: not initialized", self.name);
        match &mut self.instance {
            Instance::Fmi2Me(i) => {
                let run = self.me.as_mut().ok_or_else(not_started)?;
                return run.step(i, t, h).map_err(me_fail);
            }
            Instance::Fmi3Me(i) => {
                let run = self.me.as_mut().ok_or_else(not_started)?;
                return run.step(i, t, h).map_err(me_fail);
            }
            Instance::Fmi2(i) => text(i.do_step(t, h, true)),
            Instance::Fmi3(i) => {
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
                text(i.do_step(
                    t,
                    h,
                    true,
                    &mut event,
                    &mut terminate,
                    &mut early,
                    &mut last,
                ))
            }
        }
        .map_err(|e| fail(&e))
    }

    /// Sets one element by name from its text (FMI 3.0: its array read, changed and set).
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let e = self.element_or_error(name)?.clone();
        let bad =
            |e: &dyn std::fmt::Display| format!("{}: cannot set {name} = {value}: {e}", self.name);
        let mut s = self.select(&[name.to_string()])?;
        let number = || value.parse::<f64>().map_err(|x| bad(&x));
        let integer = || value.parse::<i32>().map_err(|x| bad(&x));
        let boolean = matches!(value, "1" | "true" | "True");
        match e.kind {
            "Real" => editions!(&mut self.instance, i =>
            text(i.set_real(&[e.vr], &[number()?])),
            {
                text(i.get_float64(&[e.vr], &mut s.reals)).map_err(|x| bad(&x))?;
                s.reals[e.index] = number()?;
                text(i.set_float64(&[e.vr], &s.reals))
            }),
            "Integer" => editions!(&mut self.instance, i =>
            text(i.set_integer(&[e.vr], &[integer()?])),
            {
                text(i.get_int32(&[e.vr], &mut s.integers)).map_err(|x| bad(&x))?;
                s.integers[e.index] = integer()?;
                text(i.set_int32(&[e.vr], &s.integers))
            }),
            "Boolean" => editions!(&mut self.instance, i =>
            text(i.set_boolean(&[e.vr], &[boolean as i32])),
            {
                text(i.get_boolean(&[e.vr], &mut s.booleans)).map_err(|x| bad(&x))?;
                s.booleans[e.index] = boolean;
                text(i.set_boolean(&[e.vr], &s.booleans))
            }),
            k => return Err(format!("{}: {name} is a {k} variable", self.name)),
        }
        .map_err(|x| bad(&x))
    }
}
