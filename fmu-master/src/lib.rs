//! The coupling that `arm-master` runs, as a library: FMUs loaded by path on the rust-fmi
//! importer, parameters set by name, docs/interface.md's exchange at a communication point, and rows
//! of outputs read for recording. `arm-master` (src/main.rs) adds the options, recording and
//! output files; the in-process closed-loop benchmark (benches/closed_loop.rs) drives the same
//! loop.

pub mod table;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::ScalarVariable;
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::path::Path;

/// Value reference and type of each variable, by name.
pub type Variables = HashMap<String, (u32, String)>;

/// An instantiated FMU with its variables by name.
pub struct Fmu {
    pub name: String,
    import: Fmi2Import,
    pub instance: InstanceCS,
    variables: Variables,
    /// The outputs in modelDescription order: what a row of the CSV records.
    pub outputs: Vec<String>,
}

/// Reads a list of variables of mixed types into one row of floats, one get call per type.
pub struct Recorder {
    reals: (Vec<u32>, Vec<usize>, Vec<f64>),
    integers: (Vec<u32>, Vec<usize>, Vec<i32>),
    booleans: (Vec<u32>, Vec<usize>, Vec<i32>),
}

impl Recorder {
    pub fn new(fmu: &Fmu, names: &[String]) -> Result<Self, String> {
        let mut r = Recorder {
            reals: Default::default(),
            integers: Default::default(),
            booleans: Default::default(),
        };
        for (pos, name) in names.iter().enumerate() {
            let (vr, kind) = &fmu.variables[name];
            let group = match kind.as_str() {
                "Real" => (&mut r.reals.0, &mut r.reals.1),
                "Integer" => (&mut r.integers.0, &mut r.integers.1),
                "Boolean" => (&mut r.booleans.0, &mut r.booleans.1),
                k => {
                    return Err(format!(
                        "{}: cannot record {name}, a {k} variable",
                        fmu.name
                    ))
                }
            };
            group.0.push(*vr);
            group.1.push(pos);
        }
        r.reals.2 = vec![0.0; r.reals.0.len()];
        r.integers.2 = vec![0; r.integers.0.len()];
        r.booleans.2 = vec![0; r.booleans.0.len()];
        Ok(r)
    }

    pub fn read(&mut self, fmu: &mut Fmu, row: &mut [f64]) -> Result<(), String> {
        let fail = |e: &dyn std::fmt::Display| format!("{} get: {e}", fmu.name);
        let (vrs, pos, values) = &mut self.reals;
        fmu.instance.get_real(vrs, values).map_err(|e| fail(&e))?;
        pos.iter()
            .zip(values.iter())
            .for_each(|(&p, &v)| row[p] = v);
        let (vrs, pos, values) = &mut self.integers;
        fmu.instance
            .get_integer(vrs, values)
            .map_err(|e| fail(&e))?;
        pos.iter()
            .zip(values.iter())
            .for_each(|(&p, &v)| row[p] = v as f64);
        let (vrs, pos, values) = &mut self.booleans;
        fmu.instance
            .get_boolean(vrs, values)
            .map_err(|e| fail(&e))?;
        pos.iter()
            .zip(values.iter())
            .for_each(|(&p, &v)| row[p] = v as f64);
        Ok(())
    }
}

fn kind(v: &ScalarVariable) -> &'static str {
    use fmi::schema::fmi2::ScalarVariableElement as E;
    match v.elem {
        E::Real { .. } => "Real",
        E::Integer { .. } | E::Enumeration => "Integer",
        E::Boolean { .. } => "Boolean",
        E::String => "String",
    }
}

/// The platform folder of the binaries this master loads (FMI 2.0 §2.3).
const PLATFORM: &str = "binaries/linux64/";

/// Unpacks the FMU at `path` into a temporary folder, all but the other platforms' binaries
/// (fmi::import extracts every file, and the Windows DLLs tripled the time a run spends
/// unzipping), and imports it from there.
fn import(path: &Path) -> Result<Fmi2Import, String> {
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
        if entry.is_dir() || (name.starts_with("binaries/") && !name.starts_with(PLATFORM)) {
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
    Fmi2Import::new(dir, &xml).map_err(|e| fail(&e))
}

impl Fmu {
    /// Loads the FMU at `path` and instantiates it for Co-Simulation as `name`.
    pub fn open(path: &Path, name: &str) -> Result<Fmu, String> {
        let import = import(path)?;
        let all = &import.model_description().model_variables.variables;
        let variables = all
            .iter()
            .map(|v| (v.name.clone(), (v.value_reference, kind(v).to_string())))
            .collect();
        let outputs = all
            .iter()
            .filter(|v| v.causality == fmi::schema::fmi2::Causality::Output)
            .map(|v| v.name.clone())
            .collect();
        let instance = Self::instantiate(&import, name)?;
        Ok(Fmu {
            name: name.into(),
            import,
            instance,
            variables,
            outputs,
        })
    }

    fn instantiate(import: &Fmi2Import, name: &str) -> Result<InstanceCS, String> {
        import
            .instantiate_cs(name, false, true)
            .map_err(|e| format!("instantiate {name}: {e}"))
    }

    /// Replaces the instance by a fresh one (not yet initialized).
    pub fn reinstantiate(&mut self) -> Result<(), String> {
        self.instance = Self::instantiate(&self.import, &self.name)?;
        Ok(())
    }

    /// fmi2SetupExperiment from t = 0, the parameters by name, and the initialization.
    pub fn initialize(&mut self, params: &[(String, String)]) -> Result<(), String> {
        let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
        self.instance
            .setup_experiment(None, 0.0, None)
            .map_err(|e| fail("setup", &e))?;
        for (n, v) in params {
            self.set(n, v)?;
        }
        self.instance
            .enter_initialization_mode()
            .map_err(|e| fail(&self.name, &e))?;
        self.instance
            .exit_initialization_mode()
            .map_err(|e| fail(&format!("{} (check the log above)", self.name), &e))?;
        Ok(())
    }

    pub fn has(&self, name: &str) -> bool {
        self.variables.contains_key(name)
    }

    /// The value references of `names`.
    pub fn vrs(&self, names: impl IntoIterator<Item = String>) -> Result<Vec<u32>, String> {
        names.into_iter().map(|n| self.vr(&n)).collect()
    }

    pub fn vr(&self, name: &str) -> Result<u32, String> {
        self.variables
            .get(name)
            .map(|v| v.0)
            .ok_or_else(|| format!("{} has no variable '{name}'", self.name))
    }

    pub fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
        let (vr, kind) = self
            .variables
            .get(name)
            .cloned()
            .ok_or_else(|| format!("{} has no variable '{name}'", self.name))?;
        let bad =
            |e: &dyn std::fmt::Display| format!("{}: cannot set {name} = {value}: {e}", self.name);
        match kind.as_str() {
            "Real" => self
                .instance
                .set_real(&[vr], &[value.parse::<f64>().map_err(|e| bad(&e))?]),
            "Integer" => self
                .instance
                .set_integer(&[vr], &[value.parse::<i32>().map_err(|e| bad(&e))?]),
            "Boolean" => {
                let b = matches!(value, "1" | "true" | "True");
                self.instance.set_boolean(&[vr], &[b as i32])
            }
            k => return Err(format!("{}: {name} is a {k} variable", self.name)),
        }
        .map(|_| ())
        .map_err(|e| bad(&e))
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
    meas_out: Vec<u32>,
    meas_in: Vec<u32>,
    cmd_out: Vec<u32>,
    cmd_in: Vec<u32>,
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
            meas_out: plant.vrs(wiring.to_controller.0)?,
            meas_in: controller.vrs(wiring.to_controller.1)?,
            cmd_out: controller.vrs(wiring.to_plant.0)?,
            cmd_in: plant.vrs(wiring.to_plant.1)?,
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
        let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
        let jacobi = self.setup.exchange == Exchange::Jacobi;
        self.plant
            .instance
            .get_real(&self.meas_out, &mut self.y)
            .map_err(|e| fail("plant get", &e))?;
        if jacobi {
            self.read_command()?;
        }
        self.controller
            .instance
            .set_real(&self.meas_in, &self.y)
            .map_err(|e| fail("controller set", &e))?;
        if !jacobi {
            self.read_command()?;
        }
        self.plant
            .instance
            .set_real(&self.cmd_in, &self.u)
            .map_err(|e| fail("plant set", &e))?;
        Ok(())
    }

    fn read_command(&mut self) -> Result<(), String> {
        self.controller
            .instance
            .get_real(&self.cmd_out, &mut self.u)
            .map(|_| ())
            .map_err(|e| format!("controller get: {e}"))
    }

    /// fmi2DoStep(t, h) on the plant, then on the controller.
    pub fn step(&mut self, t: f64, h: f64) -> Result<(), String> {
        let fail = |what: String, e: &dyn std::fmt::Display| format!("{what}: {e}");
        self.plant
            .instance
            .do_step(t, h, true)
            .map_err(|e| fail(format!("plant doStep at t = {t}"), &e))?;
        self.controller
            .instance
            .do_step(t, h, true)
            .map_err(|e| fail(format!("controller doStep at t = {t}"), &e))?;
        Ok(())
    }
}
