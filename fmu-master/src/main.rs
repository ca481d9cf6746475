//! `arm-master`: runs ArmPlant and SdreController (or any FMUs with the docs/interface.md names)
//! coupled in docs/interface.md's calling order, on the rust-fmi importer, and writes a CSV.
//!
//! ```text
//! arm-master [--fmi 2|3] [--plant P.fmu] [--controller C.fmu] [--mode motor|torque]
//!            [--coupling sequential|jacobi] [--step H] [--stop-time T] [--out FILE.csv]
//!            [--record-every N] [--progress] [--abort-error E] [--binary] [--serve]
//!            [--plant-interface cs|me] [--plant-rel-tol TOL] [--plant-name KEY=NAME[,NAME,NAME]]…
//!            [--plant-param NAME=VALUE]… [--controller-param NAME=VALUE]…
//! ```
//! Defaults: target/fmu/ArmPlant.fmu, target/fmu/SdreController.fmu (with `--fmi 3` the FMI 3.0
//! editions in target/fmu/fmi3/; each FMU is loaded by the importer of its own edition, so a
//! pair may mix them), motor mode, 1 ms, 3 s,
//! results/native.csv, every step recorded. `--abort-error E` ends the run (exit status 0, the
//! CSV up to that point) once max_k |q_k − q_ref,k| exceeds E or is not finite (q the plant's
//! `q` where it offers or maps it, else its `q_meas`): a diverging
//! run would otherwise take the plant's integrator a very long time. `--binary` writes the same
//! header line followed by the rows as little-endian f64 instead of text (exact, and an order of
//! magnitude cheaper to write and to read). A row holds every output of both FMUs (the
//! controller's prefixed `ctrl.`; Integer and Boolean outputs as numbers), with 17 significant
//! digits.
//!
//! `--serve` loads the FMUs once and then runs once per line of standard input, each run from
//! fresh instances with the line's plant parameters (`serve`: the protocol); armsim's sweep
//! workers keep one such process each.
//!
//! A plant of another make (src/me.rs, src/plant.rs):
//! - `--plant-interface cs|me`: Co-Simulation, or Model Exchange integrated by the master between
//!   the communication points with the inputs held (adaptive Dormand–Prince 5(4), relative and
//!   absolute tolerance `--plant-rel-tol`, default 1e-9; time events stop the integration; a
//!   plant with event indicators is refused). Default: cs where the plant offers it, else me;
//!   an interface the plant lacks is an error. FMI 2.0 and FMI 3.0 plants.
//! - `--plant-name KEY=NAME1,NAME2,NAME3` (a vector) or `KEY=NAME` (a scalar), repeatable: the
//!   plant's names of the coupling's KEY, one of q_meas, qd_meas, i, V, tau, actuator_mode, q, qd.
//!   An unmapped key is the plant's own name where it has it; the mode's needs (q_meas, qd_meas and
//!   V or tau) must be there. A declared unit must be the coupling's (rad, rad/s, A, V, N.m) or
//!   deg, deg/s, which are converted. The plant's outputs are recorded under its own names, in
//!   its units, followed by the mapped coupling outputs (q_meas[k], qd_meas[k], i[k], q[k],
//!   qd[k]) under the coupling's names, in the coupling's units, where the plant has no output of
//!   that name.

use fmu_master::{names, plant, table, Coupling, Exchange, Interface, Recorder, Setup};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::process::exit;
use std::time::Instant;

struct Options {
    plant: Option<PathBuf>,
    controller: Option<PathBuf>,
    fmi: u32,
    mode: String,
    exchange: Exchange,
    step: f64,
    stop_time: f64,
    out: PathBuf,
    record_every: u64,
    progress: bool,
    abort_error: Option<f64>,
    binary: bool,
    serve: bool,
    plant_interface: Interface,
    plant_rel_tol: Option<f64>,
    plant_names: Vec<(String, Vec<String>)>,
    plant_params: Vec<(String, String)>,
    controller_params: Vec<(String, String)>,
}

fn usage(message: &str) -> ! {
    eprintln!("error: {message}");
    eprintln!(
        "usage: arm-master [--fmi 2|3] [--plant P.fmu] [--controller C.fmu] [--mode motor|torque] [--coupling sequential|jacobi] [--step H] \
         [--stop-time T] [--out FILE.csv] [--record-every N] [--progress] [--abort-error E] [--binary] [--serve] \
         [--plant-interface cs|me] [--plant-rel-tol TOL] [--plant-name KEY=NAME1,NAME2,NAME3 | KEY=NAME]... \
         [--plant-param NAME=VALUE]... [--controller-param NAME=VALUE]...\n\
         --plant-name KEY: q_meas, qd_meas, i, V, tau, actuator_mode, q, qd (the coupling's plant-side names)"
    );
    exit(2)
}

fn parse_args() -> Options {
    let mut o = Options {
        plant: None,
        controller: None,
        fmi: 2,
        mode: "motor".into(),
        exchange: Exchange::Sequential,
        step: 1e-3,
        stop_time: 3.0,
        out: "results/native.csv".into(),
        record_every: 1,
        progress: false,
        abort_error: None,
        binary: false,
        serve: false,
        plant_interface: Interface::Auto,
        plant_rel_tol: None,
        plant_names: Vec::new(),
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
            "--plant" => o.plant = Some(value().into()),
            "--controller" => o.controller = Some(value().into()),
            "--fmi" => {
                o.fmi = match value().as_str() {
                    "2" => 2,
                    "3" => 3,
                    e => usage(&format!("--fmi {e}: use 2 or 3")),
                }
            }
            "--mode" => o.mode = value(),
            "--coupling" => {
                o.exchange = match value().as_str() {
                    "sequential" => Exchange::Sequential,
                    "jacobi" => Exchange::Jacobi,
                    c => usage(&format!("--coupling {c}: use sequential or jacobi")),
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
            "--serve" => o.serve = true,
            "--plant-interface" => {
                o.plant_interface = match value().as_str() {
                    "cs" => Interface::CoSimulation,
                    "me" => Interface::ModelExchange,
                    i => usage(&format!("--plant-interface {i}: use cs or me")),
                }
            }
            "--plant-rel-tol" => {
                let tol = number(value());
                if !(tol > 0.0 && tol.is_finite()) {
                    usage("--plant-rel-tol must be > 0");
                }
                o.plant_rel_tol = Some(tol);
            }
            "--plant-name" => match plant::parse(&value()) {
                Ok(mapping) => o.plant_names.push(mapping),
                Err(e) => usage(&e),
            },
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

/// The loop of the options' FMUs, opened once: its recorders and the names of its record.
struct Loop {
    pair: Coupling,
    plant_recorder: Recorder,
    ctrl_recorder: Recorder,
    mapped_recorder: Recorder,
    mapped: Vec<(String, String, f64)>,
    q_ref_vr: fmu_master::Selection,
    header: Vec<String>,
    rows: (Vec<f64>, Vec<f64>, Vec<f64>),
}

fn open(o: &Options) -> Result<Loop, String> {
    let setup = Setup {
        mode: o.mode.clone(),
        exchange: o.exchange,
        step: Some(o.step),
        plant_params: o.plant_params.clone(),
        controller_params: o.controller_params.clone(),
        plant_interface: o.plant_interface,
        plant_rel_tol: o.plant_rel_tol,
        plant_names: o.plant_names.clone(),
    };
    let dir = PathBuf::from(if o.fmi == 3 {
        "target/fmu/fmi3"
    } else {
        "target/fmu"
    });
    let plant = o.plant.clone().unwrap_or_else(|| dir.join("ArmPlant.fmu"));
    let controller = o
        .controller
        .clone()
        .unwrap_or_else(|| dir.join("SdreController.fmu"));
    let pair = Coupling::open(&plant, &controller, setup)?;
    let (rec_plant, rec_ctrl) = (pair.plant.outputs.clone(), pair.controller.outputs.clone());
    let plant_recorder = Recorder::new(&pair.plant, &rec_plant)?;
    let ctrl_recorder = Recorder::new(&pair.controller, &rec_ctrl)?;
    // The coupling's outputs the plant has under other names, in the coupling's units.
    let mapped = pair.mapped_outputs();
    let rec_mapped: Vec<String> = mapped.iter().map(|(_, p, _)| p.clone()).collect();
    let mapped_recorder = Recorder::new(&pair.plant, &rec_mapped)?;
    let q_ref_vr = pair
        .controller
        .select(&names("q_ref").collect::<Vec<_>>())?;
    let controller = &table::record()?.controller;
    let header: Vec<String> = std::iter::once("time".to_string())
        .chain(pair.record_names()?)
        .chain(mapped.iter().map(|(c, _, _)| c.clone()))
        .chain(rec_ctrl.iter().map(|n| format!("{controller}{n}")))
        .collect();
    let rows = (
        vec![0.0; rec_plant.len()],
        vec![0.0; mapped.len()],
        vec![0.0; rec_ctrl.len()],
    );
    Ok(Loop {
        pair,
        plant_recorder,
        ctrl_recorder,
        mapped_recorder,
        mapped,
        q_ref_vr,
        header,
        rows,
    })
}

/// One run of the loop (its FMUs initialized) into `out`; returns the loop's wall time.
fn run_loop(
    l: &mut Loop,
    o: &Options,
    out: &Path,
    abort_error: Option<f64>,
) -> Result<f64, String> {
    let fail = |what: &str, e: &dyn std::fmt::Display| format!("{what}: {e}");
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| fail(&dir.display().to_string(), &e))?;
    }
    // Overwritten in place and cut to the new length after the run: re-creating (truncating)
    // the previous run's file of a few MB costs `--serve` about 5 ms a run on ext4, about an
    // eighth of the default scenario's loop.
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(out)
        .map_err(|e| fail(&out.display().to_string(), &e))?;
    let mut csv = std::io::BufWriter::with_capacity(1 << 20, file);
    writeln!(csv, "{}", l.header.join(",")).map_err(|e| fail("write", &e))?;
    let (mut q, mut q_ref) = (vec![0.0; 3], vec![0.0; 3]);
    let steps = (o.stop_time / o.step).round() as u64;
    let mut progress = Progress::new();
    let pair = &mut l.pair;
    let (rp, rm, rc) = &mut l.rows;
    let started = Instant::now();
    for k in 0..=steps {
        let t = k as f64 * o.step;
        pair.exchange()?;
        let mut aborted = false;
        if let Some(bound) = abort_error {
            pair.angles(&mut q)?;
            pair.controller.get_reals(&mut l.q_ref_vr, &mut q_ref)?;
            let error = (0..3).map(|j| (q[j] - q_ref[j]).abs()).fold(0.0, f64::max);
            if error > bound || q.iter().any(|x| !x.is_finite()) {
                eprintln!("arm-master: stopped at t = {t}: tracking error {error:e} rad above --abort-error {bound}");
                aborted = true;
            }
        }
        if k % o.record_every == 0 || k == steps || aborted {
            l.plant_recorder.read(&mut pair.plant, rp)?;
            l.mapped_recorder.read(&mut pair.plant, rm)?;
            for (x, (_, _, f)) in rm.iter_mut().zip(&l.mapped) {
                if *f != 1.0 {
                    *x /= f;
                }
            }
            l.ctrl_recorder.read(&mut pair.controller, rc)?;
            let row = std::iter::once(t)
                .chain(rp.iter().copied())
                .chain(rm.iter().copied())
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
            progress.show(
                k as f64 / steps as f64,
                &format!(
                    "  t = {t:7.3} s  ({:3.0} %)",
                    100.0 * k as f64 / steps as f64
                ),
            );
        }
        pair.step(t, o.step)?;
    }
    let mut file = csv.into_inner().map_err(|e| fail("write", e.error()))?;
    let written = file.stream_position().map_err(|e| fail("write", &e))?;
    file.set_len(written).map_err(|e| fail("write", &e))?;
    let wall = started.elapsed().as_secs_f64();
    if o.progress {
        progress.finish(&format!(
            "  t = {:7.3} s  (100 %) in {wall:.1} s",
            o.stop_time
        ));
    }
    Ok(wall)
}

fn run(o: &Options) -> Result<(), String> {
    let mut l = open(o)?;
    let wall = run_loop(&mut l, o, &o.out, o.abort_error)?;
    let steps = (o.stop_time / o.step).round() as u64;
    eprintln!(
        "arm-master: {steps} steps of {} s ({} s simulated) in {wall:.6} s wall ({:.0}x real time); wrote {}",
        o.step,
        o.stop_time,
        o.stop_time / wall,
        o.out.display()
    );
    Ok(())
}

/// `--serve`: the FMUs loaded once, then one run per line of standard input, each from fresh
/// instances (fmi2Instantiate from the loaded libraries) initialized with the line's plant
/// parameters. A line: tab-separated fields, the output file, the abort error (or `-` for none),
/// then `NAME=VALUE` plant parameters (instead of the --plant-param ones). Each run answers one
/// line on standard output: `ok<TAB>loop seconds`, or `error<TAB>message` (the next line is
/// served still). Ends at the end of the input.
fn serve(o: &Options) -> Result<(), String> {
    use std::io::BufRead;
    let mut l = open(o)?;
    let mut answer = std::io::stdout().lock();
    for line in std::io::stdin().lock().lines() {
        let line = line.map_err(|e| format!("stdin: {e}"))?;
        if line.is_empty() {
            continue;
        }
        let result = serve_line(&mut l, o, &line);
        let text = match result {
            Ok(wall) => format!("ok\t{wall}"),
            Err(e) => format!("error\t{}", e.replace(['\n', '\t'], " ")),
        };
        writeln!(answer, "{text}")
            .and_then(|_| answer.flush())
            .map_err(|e| format!("stdout: {e}"))?;
    }
    Ok(())
}

fn serve_line(l: &mut Loop, o: &Options, line: &str) -> Result<f64, String> {
    let mut fields = line.split('\t');
    let out = PathBuf::from(fields.next().unwrap_or_default());
    let abort_error = match fields.next() {
        None | Some("-") => None,
        Some(e) => Some(
            e.parse::<f64>()
                .map_err(|_| format!("abort error '{e}' is not a number"))?,
        ),
    };
    let params = fields
        .map(|f| match f.split_once('=') {
            Some((n, v)) => Ok((n.to_string(), v.to_string())),
            None => Err(format!("'{f}' is not NAME=VALUE")),
        })
        .collect::<Result<Vec<_>, String>>()?;
    l.pair.restart_with(&params)?;
    run_loop(l, o, &out, abort_error)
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
    let result = if options.serve {
        serve(&options)
    } else {
        run(&options)
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        exit(1);
    }
}

/// Progress lines on stderr: redrawn in place on a terminal, a few plain lines (at 25, 50 and
/// 75 %) when stderr is a pipe or a file, as armsim/progress.py does.
struct Progress {
    terminal: bool,
    marks: std::vec::IntoIter<f64>,
    next: Option<f64>,
}

impl Progress {
    fn new() -> Self {
        use std::io::IsTerminal;
        let mut marks = vec![0.25, 0.5, 0.75].into_iter();
        let next = marks.next();
        Progress {
            terminal: std::io::stderr().is_terminal(),
            marks,
            next,
        }
    }

    fn show(&mut self, done: f64, text: &str) {
        if self.terminal {
            eprint!("\r{text}");
        } else if self.next.is_some_and(|mark| done >= mark) {
            while self.next.is_some_and(|mark| done >= mark) {
                self.next = self.marks.next();
            }
            eprintln!("{text}");
        }
    }

    fn finish(&self, text: &str) {
        if self.terminal {
            eprintln!("\r{text}");
        } else {
            eprintln!("{text}");
        }
    }
}
