//! `arm-master`: runs ArmPlant and SdreController (or any FMUs with the INTERFACE.md names)
//! coupled in INTERFACE.md's calling order, on the rust-fmi importer, and writes a CSV.
//!
//! ```text
//! arm-master [--plant P.fmu] [--controller C.fmu] [--mode motor|torque] [--step H]
//!            [--stop-time T] [--out FILE.csv] [--record-every N] [--progress] [--abort-error E]
//!            [--binary]
//!            [--plant-param NAME=VALUE]… [--controller-param NAME=VALUE]…
//! ```
//! Defaults: target/fmu/ArmPlant.fmu, target/fmu/SdreController.fmu, motor mode, 1 ms, 3 s,
//! results/native.csv, every step recorded. `--abort-error E` ends the run (exit status 0, the
//! CSV up to that point) once max_k |q_k − q_ref,k| exceeds E or is not finite: a diverging
//! run would otherwise take the plant's integrator a very long time. `--binary` writes the same
//! header line followed by the rows as little-endian f64 instead of text (exact, and an order of
//! magnitude cheaper to write and to read). A row holds every output of both FMUs (the
//! controller's prefixed `ctrl.`; Integer and Boolean outputs as numbers), with 17 significant
//! digits.

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::schema::fmi2::ScalarVariable;
use fmi::traits::FmiImport;
use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::exit;
use std::time::Instant;

struct Options {
    plant: PathBuf,
    controller: PathBuf,
    motor_mode: bool,
    step: f64,
    stop_time: f64,
    out: PathBuf,
    record_every: u64,
    progress: bool,
    abort_error: Option<f64>,
    binary: bool,
    plant_params: Vec<(String, String)>,
    controller_params: Vec<(String, String)>,
}

fn usage(message: &str) -> ! {
    eprintln!("error: {message}");
    eprintln!(
        "usage: arm-master [--plant P.fmu] [--controller C.fmu] [--mode motor|torque] [--step H] \
         [--stop-time T] [--out FILE.csv] [--record-every N] [--progress] [--abort-error E] [--binary] [--plant-param NAME=VALUE]... [--controller-param NAME=VALUE]..."
    );
    exit(2)
}

fn parse_args() -> Options {
    let mut o = Options {
        plant: "target/fmu/ArmPlant.fmu".into(),
        controller: "target/fmu/SdreController.fmu".into(),
        motor_mode: true,
        step: 1e-3,
        stop_time: 3.0,
        out: "results/native.csv".into(),
        record_every: 1,
        progress: false,
        abort_error: None,
        binary: false,
        plant_params: Vec::new(),
        controller_params: Vec::new(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let mut value = || {
            args.next()
                .unwrap_or_else(|| usage(&format!("{flag} needs a value")))
        };
        let number = |s: String| {
            s.parse::<f64>()
                .unwrap_or_else(|_| usage(&format!("{flag}: '{s}' is not a number")))
        };
        let pair = |s: String| match s.split_once('=') {
            Some((n, v)) => (n.to_string(), v.to_string()),
            None => usage(&format!("{flag}: '{s}' is not NAME=VALUE")),
        };
        match flag.as_str() {
            "--plant" => o.plant = value().into(),
            "--controller" => o.controller = value().into(),
            "--mode" => {
                o.motor_mode = match value().as_str() {
                    "motor" => true,
                    "torque" => false,
                    m => usage(&format!("--mode {m}: use motor or torque")),
                }
            }
            "--step" => o.step = number(value()),
            "--stop-time" => o.stop_time = number(value()),
            "--out" => o.out = value().into(),
            "--record-every" => {
                o.record_every = value()
                    .parse()
                    .ok()
                    .filter(|n| *n > 0)
                    .unwrap_or_else(|| usage("--record-every needs a whole number > 0"))
            }
            "--progress" => o.progress = true,
            "--abort-error" => o.abort_error = Some(number(value())),
            "--binary" => o.binary = true,
            "--plant-param" => o.plant_params.push(pair(value())),
            "--controller-param" => o.controller_params.push(pair(value())),
            "-h" | "--help" => usage("help requested"),
            f => usage(&format!("unknown option {f}")),
        }
    }
    if !(o.step > 0.0 && o.stop_time > 0.0) {
        usage("--step and --stop-time must be > 0");
    }
    o
}

/// Value reference and type of each variable, by name.
type Variables = HashMap<String, (u32, String)>;

/// An instantiated FMU with its variables by name.
struct Fmu {
    name: String,
    instance: InstanceCS,
    variables: Variables,
    /// The outputs in modelDescription order: what a row of the CSV records.
    outputs: Vec<String>,
}

/// Reads a list of variables of mixed types into one row of floats, one get call per type.
struct Recorder {
    reals: (Vec<u32>, Vec<usize>, Vec<f64>),
    integers: (Vec<u32>, Vec<usize>, Vec<i32>),
    booleans: (Vec<u32>, Vec<usize>, Vec<i32>),
}

impl Recorder {
    fn new(fmu: &Fmu, names: &[String]) -> Result<Self, String> {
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

    fn read(&mut self, fmu: &mut Fmu, row: &mut [f64]) -> Result<(), String> {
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

impl Fmu {
    fn load(path: &PathBuf) -> Result<(Fmi2Import, Variables, Vec<String>), String> {
        let import: Fmi2Import = fmi::import::from_path(path)
            .map_err(|e| format!("cannot load {}: {e}", path.display()))?;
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
        Ok((import, variables, outputs))
    }

    fn vr(&self, name: &str) -> Result<u32, String> {
        self.variables
            .get(name)
            .map(|v| v.0)
            .ok_or_else(|| format!("{} has no variable '{name}'", self.name))
    }

    fn set(&mut self, name: &str, value: &str) -> Result<(), String> {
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

fn run(o: &Options) -> Result<(), String> {
    let (plant_import, plant_vars, plant_outputs) = Fmu::load(&o.plant)?;
    let (ctrl_import, ctrl_vars, ctrl_outputs) = Fmu::load(&o.controller)?;
    let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
    let mut plant = Fmu {
        name: "plant".into(),
        instance: plant_import
            .instantiate_cs("plant", false, true)
            .map_err(|e| fail("instantiate plant", &e))?,
        variables: plant_vars,
        outputs: plant_outputs,
    };
    let mut ctrl = Fmu {
        name: "controller".into(),
        instance: ctrl_import
            .instantiate_cs("controller", false, true)
            .map_err(|e| fail("instantiate controller", &e))?,
        variables: ctrl_vars,
        outputs: ctrl_outputs,
    };
    let (mode, command) = if o.motor_mode {
        ("0", "V")
    } else {
        ("1", "tau")
    };
    for (fmu, params, mode_param) in [
        (&mut plant, &o.plant_params, "actuator_mode"),
        (&mut ctrl, &o.controller_params, "output_mode"),
    ] {
        fmu.instance
            .setup_experiment(None, 0.0, None)
            .map_err(|e| fail("setup", &e))?;
        if fmu.variables.contains_key(mode_param) {
            fmu.set(mode_param, mode)?;
        }
        for (n, v) in params {
            fmu.set(n, v)?;
        }
        fmu.instance
            .enter_initialization_mode()
            .map_err(|e| fail(&fmu.name, &e))?;
        fmu.instance
            .exit_initialization_mode()
            .map_err(|e| fail(&format!("{} (check the log above)", fmu.name), &e))?;
    }
    fn names(base: &str) -> impl Iterator<Item = String> + '_ {
        (1..=3).map(move |k| format!("{base}[{k}]"))
    }
    let meas: Vec<String> = names("q_meas").chain(names("qd_meas")).collect();
    let meas_out = meas
        .iter()
        .map(|n| plant.vr(n))
        .collect::<Result<Vec<_>, _>>()?;
    let meas_in = meas
        .iter()
        .map(|n| ctrl.vr(n))
        .collect::<Result<Vec<_>, _>>()?;
    let cmd_out = names(command)
        .map(|n| ctrl.vr(&n))
        .collect::<Result<Vec<_>, _>>()?;
    let cmd_in = names(command)
        .map(|n| plant.vr(&n))
        .collect::<Result<Vec<_>, _>>()?;
    let (rec_plant, rec_ctrl) = (plant.outputs.clone(), ctrl.outputs.clone());
    let mut plant_recorder = Recorder::new(&plant, &rec_plant)?;
    let mut ctrl_recorder = Recorder::new(&ctrl, &rec_ctrl)?;
    let q_vr = names("q")
        .map(|n| plant.vr(&n))
        .collect::<Result<Vec<_>, _>>()?;
    let q_ref_vr = names("q_ref")
        .map(|n| ctrl.vr(&n))
        .collect::<Result<Vec<_>, _>>()?;
    let (mut q, mut q_ref) = (vec![0.0; 3], vec![0.0; 3]);

    if let Some(dir) = o.out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| fail(&dir.display().to_string(), &e))?;
    }
    let file = std::fs::File::create(&o.out).map_err(|e| fail(&o.out.display().to_string(), &e))?;
    let mut csv = std::io::BufWriter::new(file);
    let header: Vec<String> = std::iter::once("time".to_string())
        .chain(rec_plant.iter().cloned())
        .chain(rec_ctrl.iter().map(|n| format!("ctrl.{n}")))
        .collect();
    writeln!(csv, "{}", header.join(",")).map_err(|e| fail("write", &e))?;

    let steps = (o.stop_time / o.step).round() as u64;
    let (mut y, mut u) = (vec![0.0; 6], vec![0.0; 3]);
    let (mut rp, mut rc) = (vec![0.0; rec_plant.len()], vec![0.0; rec_ctrl.len()]);
    let started = Instant::now();
    for k in 0..=steps {
        let t = k as f64 * o.step;
        plant
            .instance
            .get_real(&meas_out, &mut y)
            .map_err(|e| fail("plant get", &e))?;
        ctrl.instance
            .set_real(&meas_in, &y)
            .map_err(|e| fail("controller set", &e))?;
        ctrl.instance
            .get_real(&cmd_out, &mut u)
            .map_err(|e| fail("controller get", &e))?;
        plant
            .instance
            .set_real(&cmd_in, &u)
            .map_err(|e| fail("plant set", &e))?;
        let mut aborted = false;
        if let Some(bound) = o.abort_error {
            plant
                .instance
                .get_real(&q_vr, &mut q)
                .map_err(|e| fail("plant get", &e))?;
            ctrl.instance
                .get_real(&q_ref_vr, &mut q_ref)
                .map_err(|e| fail("controller get", &e))?;
            let error = (0..3).map(|j| (q[j] - q_ref[j]).abs()).fold(0.0, f64::max);
            if error > bound || q.iter().any(|x| !x.is_finite()) {
                eprintln!("arm-master: stopped at t = {t}: tracking error {error:e} rad above --abort-error {bound}");
                aborted = true;
            }
        }
        if k % o.record_every == 0 || k == steps || aborted {
            plant_recorder.read(&mut plant, &mut rp)?;
            ctrl_recorder.read(&mut ctrl, &mut rc)?;
            let row = std::iter::once(t)
                .chain(rp.iter().copied())
                .chain(rc.iter().copied());
            if o.binary {
                for x in row {
                    csv.write_all(&x.to_le_bytes())
                        .map_err(|e| fail("write", &e))?;
                }
            } else {
                let text: Vec<String> = row.map(|x| format!("{x:.17e}")).collect();
                writeln!(csv, "{}", text.join(",")).map_err(|e| fail("write", &e))?;
            }
        }
        if k == steps || aborted {
            break;
        }
        if o.progress && k % (steps / 20).max(1) == 0 {
            eprint!(
                "\r  t = {t:7.3} s  ({:3.0} %)",
                100.0 * k as f64 / steps as f64
            );
        }
        plant
            .instance
            .do_step(t, o.step, true)
            .map_err(|e| fail(&format!("plant doStep at t = {t}"), &e))?;
        ctrl.instance
            .do_step(t, o.step, true)
            .map_err(|e| fail(&format!("controller doStep at t = {t}"), &e))?;
    }
    csv.flush().map_err(|e| fail("write", &e))?;
    let wall = started.elapsed().as_secs_f64();
    if o.progress {
        eprintln!("\r  t = {:7.3} s  (100 %) in {wall:.1} s", o.stop_time);
    }
    eprintln!(
        "arm-master: {steps} steps of {} s ({} s simulated) in {wall:.6} s wall ({:.0}x real time); wrote {}",
        o.step,
        o.stop_time,
        o.stop_time / wall,
        o.out.display()
    );
    Ok(())
}

/// Prints the FMUs' messages (the importer passes their fmi2CallbackLogger calls to the `log`
/// facade) on stderr, as fmpy does: without it a refused parameter's reason would be lost.
struct FmuMessages;

impl log::Log for FmuMessages {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Warn
    }

    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) && record.module_path() == Some("logger") {
            eprintln!(
                "[{}] {}: {}",
                record.level(),
                record.target(),
                record.args()
            );
        }
    }

    fn flush(&self) {}
}

static FMU_MESSAGES: FmuMessages = FmuMessages;

fn main() {
    // Only fails if a logger is already set, which nothing else here does.
    let _ = log::set_logger(&FMU_MESSAGES).map(|()| log::set_max_level(log::LevelFilter::Warn));
    let options = parse_args();
    if let Err(e) = run(&options) {
        eprintln!("error: {e}");
        exit(1);
    }
}
