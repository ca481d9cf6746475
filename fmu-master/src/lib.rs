//! The coupling that `arm-master` runs, as a library: FMUs loaded by path on the rust-fmi
//! importer, parameters set by name, docs/interface.md's exchange at a communication point, and rows
//! of outputs read for recording. `arm-master` (src/main.rs) adds the options, recording and
//! output files; the in-process closed-loop benchmark (benches/closed_loop.rs) drives the same
//! loop.

pub mod table;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _, InstanceCS as Instance2};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS as Instance3;
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _};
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
}

/// The variables' elements by name.
pub type Variables = HashMap<String, Element>;

/// The importer of either edition, kept to make fresh instances.
enum Import {
    Fmi2(Fmi2Import),
    Fmi3(Fmi3Import),
}

/// A Co-Simulation instance of either edition (FMI 3.0 without Event Mode). One per FMU, made at
/// instantiation and never moved on the hot path, so its size does not matter.
#[allow(clippy::large_enum_variant)]
enum Instance {
    Fmi2(Instance2),
    Fmi3(Instance3),
}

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
    import: Import,
    instance: Instance,
    variables: Variables,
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
            let kind = fmu.element(name)?.kind;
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
/// unzipping), and imports it from there with the importer of its edition.
fn import(path: &Path) -> Result<Import, String> {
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
        let xml = without_element(&xml, "UnitDefinitions");
        Fmi3Import::new(dir, &xml)
            .map(Import::Fmi3)
            .map_err(|e| fail(&e))
    } else {
        Fmi2Import::new(dir, &xml)
            .map(Import::Fmi2)
            .map_err(|e| fail(&e))
    }
}

/// `xml` without its first `<tag>…</tag>` element, if it has one.
fn without_element(xml: &str, tag: &str) -> String {
    let (open, close) = (format!("<{tag}>"), format!("</{tag}>"));
    match (xml.find(&open), xml.find(&close)) {
        (Some(a), Some(b)) if a < b => format!("{}{}", &xml[..a], &xml[b + close.len()..]),
        _ => xml.to_string(),
    }
}

/// The elements and outputs of an FMI 2.0 description.
fn fmi2_variables(import: &Fmi2Import) -> (Variables, Vec<String>) {
    use fmi::schema::fmi2::{Causality, ScalarVariableElement as E};
    let all = &import.model_description().model_variables.variables;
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
            };
            (v.name.clone(), element)
        })
        .collect();
    let outputs = all
        .iter()
        .filter(|v| v.causality == Causality::Output)
        .map(|v| v.name.clone())
        .collect();
    (variables, outputs)
}

/// The elements (`q[1]` … `q[3]` of an array `q`, and the arrays by their own names) and the
/// outputs by element of an FMI 3.0 description.
fn fmi3_variables(import: &Fmi3Import) -> Result<(Variables, Vec<String>), String> {
    let mut variables = Variables::new();
    let mut outputs = Vec::new();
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
            },
        );
    }
    Ok((variables, outputs))
}

impl Fmu {
    /// Loads the FMU at `path` (either edition) and instantiates it for Co-Simulation as `name`.
    pub fn open(path: &Path, name: &str) -> Result<Fmu, String> {
        let import = import(path)?;
        let (variables, outputs) = match &import {
            Import::Fmi2(i) => fmi2_variables(i),
            Import::Fmi3(i) => fmi3_variables(i).map_err(|e| format!("{}: {e}", path.display()))?,
        };
        let instance = Self::instantiate(&import, name)?;
        Ok(Fmu {
            name: name.into(),
            import,
            instance,
            variables,
            outputs,
        })
    }

    /// The FMI edition: 2 or 3.
    pub fn edition(&self) -> u32 {
        match self.import {
            Import::Fmi2(_) => 2,
            Import::Fmi3(_) => 3,
        }
    }

    fn instantiate(import: &Import, name: &str) -> Result<Instance, String> {
        let fail = |e: &dyn std::fmt::Display| format!("instantiate {name}: {e}");
        match import {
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
        self.instance = Self::instantiate(&self.import, &self.name)?;
        Ok(())
    }

    /// The experiment from t = 0, the parameters by name, and the initialization.
    pub fn initialize(&mut self, params: &[(String, String)]) -> Result<(), String> {
        let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
        if let Instance::Fmi2(i) = &mut self.instance {
            i.setup_experiment(None, 0.0, None)
                .map_err(|e| fail("setup", &e))?;
        }
        for (n, v) in params {
            self.set(n, v)?;
        }
        let name = self.name.clone();
        let entered = match &mut self.instance {
            Instance::Fmi2(i) => text(i.enter_initialization_mode()),
            Instance::Fmi3(i) => text(i.enter_initialization_mode(None, 0.0, None)),
        };
        entered.map_err(|e| fail(&name, &e))?;
        let exited = match &mut self.instance {
            Instance::Fmi2(i) => text(i.exit_initialization_mode()),
            Instance::Fmi3(i) => text(i.exit_initialization_mode()),
        };
        exited.map_err(|e| fail(&format!("{name} (check the log above)"), &e))
    }

    pub fn has(&self, name: &str) -> bool {
        self.variables.contains_key(name)
    }

    fn element(&self, name: &str) -> Result<&Element, String> {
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
            let e = self.element(name)?;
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
        match (&mut self.instance, kind) {
            (Instance::Fmi2(i), "Real") => text(i.get_real(&s.vrs, &mut s.reals)),
            (Instance::Fmi2(i), "Integer") => text(i.get_integer(&s.vrs, &mut s.integers)),
            (Instance::Fmi2(i), _) => {
                // fmi2Boolean is an int: read into the integer buffer, then convert.
                let r = text(i.get_boolean(&s.vrs, &mut s.integers));
                s.booleans
                    .iter_mut()
                    .zip(&s.integers)
                    .for_each(|(o, &x)| *o = x != 0);
                r
            }
            (Instance::Fmi3(i), "Real") => text(i.get_float64(&s.vrs, &mut s.reals)),
            (Instance::Fmi3(i), "Integer") => text(i.get_int32(&s.vrs, &mut s.integers)),
            (Instance::Fmi3(i), _) => text(i.get_boolean(&s.vrs, &mut s.booleans)),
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
        match &mut self.instance {
            Instance::Fmi2(i) => text(i.set_real(&s.vrs, values)),
            Instance::Fmi3(i) => text(i.set_float64(&s.vrs, values)),
        }
        .map_err(|e| fail(&e))
    }

    /// fmi2DoStep or fmi3DoStep(t, h).
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), String> {
        let fail = |e: &dyn std::fmt::Display| format!("{} doStep at t = {t}: {e}", self.name);
        match &mut self.instance {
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
        let e = self.element(name)?.clone();
        let bad =
            |e: &dyn std::fmt::Display| format!("{}: cannot set {name} = {value}: {e}", self.name);
        let mut s = self.select(&[name.to_string()])?;
        let number = || value.parse::<f64>().map_err(|x| bad(&x));
        match (e.kind, &mut self.instance) {
            ("Real", Instance::Fmi2(i)) => text(i.set_real(&[e.vr], &[number()?])),
            ("Integer", Instance::Fmi2(i)) => {
                text(i.set_integer(&[e.vr], &[value.parse::<i32>().map_err(|x| bad(&x))?]))
            }
            ("Boolean", Instance::Fmi2(i)) => {
                let b = matches!(value, "1" | "true" | "True");
                text(i.set_boolean(&[e.vr], &[b as i32]))
            }
            ("Real", Instance::Fmi3(i)) => {
                text(i.get_float64(&[e.vr], &mut s.reals)).map_err(|x| bad(&x))?;
                s.reals[e.index] = number()?;
                text(i.set_float64(&[e.vr], &s.reals))
            }
            ("Integer", Instance::Fmi3(i)) => {
                text(i.get_int32(&[e.vr], &mut s.integers)).map_err(|x| bad(&x))?;
                s.integers[e.index] = value.parse::<i32>().map_err(|x| bad(&x))?;
                text(i.set_int32(&[e.vr], &s.integers))
            }
            ("Boolean", Instance::Fmi3(i)) => {
                text(i.get_boolean(&[e.vr], &mut s.booleans)).map_err(|x| bad(&x))?;
                s.booleans[e.index] = matches!(value, "1" | "true" | "True");
                text(i.set_boolean(&[e.vr], &s.booleans))
            }
            (k, _) => return Err(format!("{}: {name} is a {k} variable", self.name)),
        }
        .map_err(|x| bad(&x))
    }
}

/// `base[1]`, `base[2]`, `base[3]`.
pub fn names(base: &str) -> impl Iterator<Item = String> + '_ {
    (1..=3).map(move |k| format!("{base}[{k}]"))
}

/// How a communication point's values are passed (docs/interface.md §2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Exchange {
    /// docs/interface.md's order: the measurements to the controller, then its command back.
    #[default]
    Sequential,
    /// Every output read before any input is set, as libcosim and Ecos do: the command the
    /// plant gets was made before the point's measurements were set.
    Jacobi,
}

impl Exchange {
    /// The coupling's name in arm-interface/coupling.toml.
    pub fn name(self) -> &'static str {
        match self {
            Exchange::Sequential => "sequential",
            Exchange::Jacobi => "jacobi",
        }
    }
}

/// How the pair is set up: the mode of arm-interface/coupling.toml ("motor" or "torque"), the
/// exchange, and parameters by name.
#[derive(Clone, Debug, Default)]
pub struct Setup {
    pub mode: String,
    pub exchange: Exchange,
    /// The communication step, told to a controller that has `sample_time` (the step its
    /// sampled design assumes before the first fmi2DoStep) unless `controller_params` set it.
    pub step: Option<f64>,
    pub plant_params: Vec<(String, String)>,
    pub controller_params: Vec<(String, String)>,
}

/// The plant, the controller, and what docs/interface.md's coupling connects between them.
pub struct Coupling {
    pub plant: Fmu,
    pub controller: Fmu,
    setup: Setup,
    /// The parameters of the mode and the connections, before the user's.
    plant_params: Vec<(String, String)>,
    controller_params: Vec<(String, String)>,
    meas_out: Selection,
    meas_in: Selection,
    cmd_out: Selection,
    cmd_in: Selection,
    y: Vec<f64>,
    u: Vec<f64>,
}

impl Coupling {
    /// Loads and initializes both FMUs, and makes the connections of arm-interface/coupling.toml
    /// in the setup's mode: the measurements from the plant to the controller, the command
    /// back.
    pub fn open(plant: &Path, controller: &Path, setup: Setup) -> Result<Self, String> {
        let (plant, controller) = (
            Fmu::open(plant, "plant")?,
            Fmu::open(controller, "controller")?,
        );
        let has = |fmu: &str, name: &str| match fmu {
            "plant" => plant.has(name),
            _ => controller.has(name),
        };
        let coupling = setup.exchange.name();
        let wiring = table::wiring(&setup.mode, coupling, has, &setup.controller_params)?;
        let (y, u) = (
            vec![0.0; wiring.to_controller.0.len()],
            vec![0.0; wiring.to_plant.0.len()],
        );
        let mut coupling = Coupling {
            meas_out: plant.select(&wiring.to_controller.0)?,
            meas_in: controller.select(&wiring.to_controller.1)?,
            cmd_out: controller.select(&wiring.to_plant.0)?,
            cmd_in: plant.select(&wiring.to_plant.1)?,
            plant,
            controller,
            setup,
            plant_params: wiring.plant_params,
            controller_params: wiring.controller_params,
            y,
            u,
        };
        coupling.initialize()?;
        Ok(coupling)
    }

    /// Fresh instances of both FMUs, initialized as at `open`: the run starts over.
    pub fn restart(&mut self) -> Result<(), String> {
        self.plant.reinstantiate()?;
        self.controller.reinstantiate()?;
        self.initialize()
    }

    fn initialize(&mut self) -> Result<(), String> {
        let told = self
            .setup
            .step
            .filter(|_| self.controller.has("sample_time"))
            .map(|h| ("sample_time".to_string(), h.to_string()));
        for (fmu, table, told, user) in [
            (
                &mut self.plant,
                &self.plant_params,
                None,
                &self.setup.plant_params,
            ),
            (
                &mut self.controller,
                &self.controller_params,
                told,
                &self.setup.controller_params,
            ),
        ] {
            // A third-party plant need not have the mode parameter.
            let mut all: Vec<(String, String)> = table
                .iter()
                .filter(|(name, _)| fmu.has(name))
                .cloned()
                .collect();
            all.extend(told);
            all.extend(user.iter().cloned());
            fmu.initialize(&all)?;
        }
        Ok(())
    }

    /// Steps 1–3 of docs/interface.md's coupling at a communication point: y_k from the plant to
    /// the controller, the command computed from it back to the plant. In the Jacobi exchange
    /// the command is read before y_k is set.
    pub fn exchange(&mut self) -> Result<(), String> {
        let jacobi = self.setup.exchange == Exchange::Jacobi;
        self.plant.get_reals(&mut self.meas_out, &mut self.y)?;
        if jacobi {
            self.read_command()?;
        }
        self.controller.set_reals(&self.meas_in, &self.y)?;
        if !jacobi {
            self.read_command()?;
        }
        self.plant.set_reals(&self.cmd_in, &self.u)
    }

    fn read_command(&mut self) -> Result<(), String> {
        self.controller.get_reals(&mut self.cmd_out, &mut self.u)
    }

    /// fmi2DoStep or fmi3DoStep(t, h) on the plant, then on the controller.
    pub fn step(&mut self, t: f64, h: f64) -> Result<(), String> {
        self.plant.do_step(t, h)?;
        self.controller.do_step(t, h)
    }
}
