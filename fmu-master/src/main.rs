//! `arm-master`: runs ArmPlant and SdreController (or any FMUs with the INTERFACE.md names)
//! coupled in INTERFACE.md's calling order, on the rust-fmi importer, and writes a CSV.
//!
//! ```text
//! arm-master [--plant P.fmu] [--controller C.fmu] [--mode motor|torque] [--step H]
//!            [--stop-time T] [--out FILE.csv] [--record-every N]
//!            [--plant-param NAME=VALUE]… [--controller-param NAME=VALUE]…
//! ```
//! Defaults: target/fmu/ArmPlant.fmu, target/fmu/SdreController.fmu, motor mode, 1 ms, 3 s,
//! results/native.csv, every step recorded. Values are written with 17 significant digits.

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
    plant_params: Vec<(String, String)>,
    controller_params: Vec<(String, String)>,
}

fn usage(message: &str) -> ! {
    eprintln!("error: {message}");
    eprintln!(
        "usage: arm-master [--plant P.fmu] [--controller C.fmu] [--mode motor|torque] [--step H] \
         [--stop-time T] [--out FILE.csv] [--record-every N] [--plant-param NAME=VALUE]... [--controller-param NAME=VALUE]..."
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
    fn load(path: &PathBuf) -> Result<(Fmi2Import, Variables), String> {
        let import: Fmi2Import = fmi::import::from_path(path)
            .map_err(|e| format!("cannot load {}: {e}", path.display()))?;
        let variables = import
            .model_description()
            .model_variables
            .variables
            .iter()
            .map(|v| (v.name.clone(), (v.value_reference, kind(v).to_string())))
            .collect();
        Ok((import, variables))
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
    let (plant_import, plant_vars) = Fmu::load(&o.plant)?;
    let (ctrl_import, ctrl_vars) = Fmu::load(&o.controller)?;
    let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
    let mut plant = Fmu {
        name: "plant".into(),
        instance: plant_import
            .instantiate_cs("plant", false, true)
            .map_err(|e| fail("instantiate plant", &e))?,
        variables: plant_vars,
    };
    let mut ctrl = Fmu {
        name: "controller".into(),
        instance: ctrl_import
            .instantiate_cs("controller", false, true)
            .map_err(|e| fail("instantiate controller", &e))?,
        variables: ctrl_vars,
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
    let rec_plant: Vec<String> = ["q", "qd"].iter().flat_map(|b| names(b)).collect();
    let rec_ctrl: Vec<String> = ["V", "tau", "q_hat", "qd_hat", "q_ref"]
        .iter()
        .flat_map(|b| names(b))
        .collect();
    let rec_plant_vr = rec_plant
        .iter()
        .map(|n| plant.vr(n))
        .collect::<Result<Vec<_>, _>>()?;
    let rec_ctrl_vr = rec_ctrl
        .iter()
        .map(|n| ctrl.vr(n))
        .collect::<Result<Vec<_>, _>>()?;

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
    let (mut rp, mut rc) = (vec![0.0; rec_plant_vr.len()], vec![0.0; rec_ctrl_vr.len()]);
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
        if k % o.record_every == 0 || k == steps {
            plant
                .instance
                .get_real(&rec_plant_vr, &mut rp)
                .map_err(|e| fail("plant get", &e))?;
            ctrl.instance
                .get_real(&rec_ctrl_vr, &mut rc)
                .map_err(|e| fail("controller get", &e))?;
            let row: Vec<String> = std::iter::once(t)
                .chain(rp.iter().copied())
                .chain(rc.iter().copied())
                .map(|x| format!("{x:.17e}"))
                .collect();
            writeln!(csv, "{}", row.join(",")).map_err(|e| fail("write", &e))?;
        }
        if k == steps {
            break;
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
    eprintln!(
        "arm-master: {steps} steps of {} s ({} s simulated) in {wall:.6} s wall ({:.0}x real time); wrote {}",
        o.step,
        o.stop_time,
        o.stop_time / wall,
        o.out.display()
    );
    Ok(())
}

fn main() {
    let options = parse_args();
    if let Err(e) = run(&options) {
        eprintln!("error: {e}");
        exit(1);
    }
}
