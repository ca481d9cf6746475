//! The arm's coupling on the importer facade (src/import.rs): the plant and the controller set up
//! by the mode of arm-interface/coupling.toml (src/table.rs), a plant of another make bound by its
//! names (src/plant.rs), and docs/interface.md's exchange at a communication point.

use crate::import::*;
use crate::{plant, table};
use std::path::Path;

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
/// exchange, parameters by name, and how the plant is run and named.
#[derive(Clone, Debug, Default)]
pub struct Setup {
    pub mode: String,
    pub exchange: Exchange,
    /// The communication step, told to a controller that has `sample_time` (the step its
    /// sampled design assumes before the first fmi2DoStep) unless `controller_params` set it.
    pub step: Option<f64>,
    /// By the plant's names, or by the coupling's where the plant's names are bound to them.
    pub plant_params: Vec<(String, String)>,
    pub controller_params: Vec<(String, String)>,
    /// The plant's interface (Auto: Co-Simulation where it has it, else Model Exchange).
    pub plant_interface: Interface,
    /// The tolerance of a Model Exchange plant's integration (None: [`DEFAULT_REL_TOL`]).
    pub plant_rel_tol: Option<f64>,
    /// The plant's names of the coupling's plant-side names (src/plant.rs): a key (`q_meas`,
    /// `V`, `actuator_mode`, …) and three names for a vector, one for a scalar.
    pub plant_names: Vec<(String, Vec<String>)>,
}

/// The user's plant parameters by the plant's names (and in its units where they are bound to a
/// coupling name of another unit).
fn by_plant_names(
    bindings: &plant::Bindings,
    params: &[(String, String)],
) -> Result<Vec<(String, String)>, String> {
    params
        .iter()
        .map(|(n, v)| match bindings.get(n) {
            Some(b) if b.factor != 1.0 => v
                .parse::<f64>()
                .map(|x| (b.plant.clone(), (x * b.factor).to_string()))
                .map_err(|e| format!("--plant-param {n}={v}: {e}")),
            Some(b) => Ok((b.plant.clone(), v.clone())),
            None => Ok((n.clone(), v.clone())),
        })
        .collect()
}

/// `None` where every factor is 1 (the values pass unchanged, not even multiplied).
fn factors(f: Vec<f64>) -> Option<Vec<f64>> {
    f.iter().any(|&x| x != 1.0).then_some(f)
}

/// The plant, the controller, and what docs/interface.md's coupling connects between them.
pub struct Coupling {
    pub plant: Fmu,
    pub controller: Fmu,
    setup: Setup,
    /// The coupling's plant-side names bound to the plant's.
    bindings: plant::Bindings,
    /// The parameters of the mode and the connections, before the user's (the plant's by its own
    /// names).
    plant_params: Vec<(String, String)>,
    /// The user's plant parameters by the plant's names.
    user_plant_params: Vec<(String, String)>,
    controller_params: Vec<(String, String)>,
    meas_out: Selection,
    meas_in: Selection,
    cmd_out: Selection,
    cmd_in: Selection,
    /// Unit factors (plant value per coupling value) of the measurements and of the command,
    /// where any differs from 1.
    meas_factors: Option<Vec<f64>>,
    cmd_factors: Option<Vec<f64>>,
    /// The plant's angles for the abort check: its `q` where bound, else its `q_meas`.
    angles: Selection,
    angle_factors: Option<Vec<f64>>,
    y: Vec<f64>,
    u: Vec<f64>,
    /// The command in the plant's units.
    u_plant: Vec<f64>,
}

impl Coupling {
    /// Loads and initializes both FMUs, and makes the connections of arm-interface/coupling.toml
    /// in the setup's mode: the measurements from the plant to the controller, the command
    /// back. The plant runs through the setup's interface, and its variables are bound to the
    /// coupling's names by the setup's `plant_names` (src/plant.rs).
    pub fn open(plant: &Path, controller: &Path, setup: Setup) -> Result<Self, String> {
        let rel_tol = setup.plant_rel_tol.unwrap_or(DEFAULT_REL_TOL);
        let plant = Fmu::open_as(plant, "plant", setup.plant_interface, rel_tol)?;
        let controller = Fmu::open(controller, "controller")?;
        let coupling = setup.exchange.name();
        let bindings = plant::resolve(&plant, &setup.plant_names, &setup.mode, coupling)?;
        let has = |fmu: &str, name: &str| match fmu {
            "plant" => bindings.get(name).is_some(),
            _ => controller.has(name),
        };
        let wiring = table::wiring(&setup.mode, coupling, has, &setup.controller_params)?;
        let on_plant = |names: &[String]| -> (Vec<String>, Vec<f64>) {
            names.iter().map(|n| bindings.plant(n)).unzip()
        };
        let (meas_plant, meas_factors) = on_plant(&wiring.to_controller.0);
        let (cmd_plant, cmd_factors) = on_plant(&wiring.to_plant.1);
        if plant.interface() == Interface::ModelExchange {
            if let Some(n) = cmd_plant
                .iter()
                .find(|n| plant.element(n).is_some_and(|e| e.discrete))
            {
                return Err(format!(
                    "plant {}: '{n}' is a discrete input, which Model Exchange sets in Event Mode                      only; arm-master sets the command in Continuous-Time Mode, so it refuses                      such a plant (use its Co-Simulation, or armsim's fmpy master)",
                    plant.model
                ));
            }
        }
        let q = if bindings.get("q[1]").is_some() {
            "q"
        } else {
            "q_meas"
        };
        let (angles, angle_factors) = on_plant(&names(q).collect::<Vec<_>>());
        // The mode's parameters on a plant that has them (bound by its own name or mapped).
        let plant_params = wiring
            .plant_params
            .iter()
            .filter_map(|(n, v)| bindings.get(n).map(|b| (b.plant.clone(), v.clone())))
            .collect();
        let user_plant_params = by_plant_names(&bindings, &setup.plant_params)?;
        let (y, u) = (
            vec![0.0; wiring.to_controller.0.len()],
            vec![0.0; wiring.to_plant.0.len()],
        );
        let mut coupling = Coupling {
            meas_out: plant.select(&meas_plant)?,
            meas_in: controller.select(&wiring.to_controller.1)?,
            cmd_out: controller.select(&wiring.to_plant.0)?,
            cmd_in: plant.select(&cmd_plant)?,
            angles: plant.select(&angles)?,
            meas_factors: factors(meas_factors),
            cmd_factors: factors(cmd_factors),
            angle_factors: factors(angle_factors),
            plant,
            controller,
            setup,
            bindings,
            plant_params,
            user_plant_params,
            controller_params: wiring.controller_params,
            u_plant: u.clone(),
            y,
            u,
        };
        coupling.initialize()?;
        Ok(coupling)
    }

    /// The coupling's outputs bound to plant outputs of other names (`q_meas[1]` to
    /// `arm.phi1`, …) or in other units (`q_meas[1]` in deg), for the record: (the coupling's
    /// name, the plant's, the unit factor), in the order of the mode's signals. Those the plant
    /// has under the coupling's names and units are among its own outputs already; a plant
    /// output whose name a translated one takes is recorded as `plant.<name>` (`record_names`).
    pub fn mapped_outputs(&self) -> Vec<(String, String, f64)> {
        self.bindings
            .iter()
            .filter(|(c, b)| {
                (b.plant != **c || b.factor != 1.0)
                    && self
                        .plant
                        .element(&b.plant)
                        .is_some_and(|e| e.causality == "output")
            })
            .map(|(c, b)| (c.clone(), b.plant.clone(), b.factor))
            .collect()
    }

    /// The record's names of the plant's own outputs: each as it is, but `plant.<name>` where a
    /// translated coupling output takes the name (coupling.toml's [record], which armsim reads).
    pub fn record_names(&self) -> Result<Vec<String>, String> {
        let shadowed = &table::record()?.shadowed;
        let translated = self.mapped_outputs();
        Ok(self
            .plant
            .outputs
            .iter()
            .map(|n| match translated.iter().any(|(c, _, _)| c == n) {
                true => format!("{shadowed}{n}"),
                false => n.clone(),
            })
            .collect())
    }

    /// The plant's angles in rad: its `q` where the plant offers (or maps) it, else its `q_meas`.
    pub fn angles(&mut self, q: &mut [f64]) -> Result<(), String> {
        self.plant.get_reals(&mut self.angles, q)?;
        if let Some(f) = &self.angle_factors {
            q.iter_mut().zip(f).for_each(|(x, f)| *x /= f);
        }
        Ok(())
    }

    /// Fresh instances of both FMUs, initialized as at `open` but with these plant parameters
    /// (as `Setup::plant_params`) instead of the setup's: another run of the same loop, the
    /// FMUs' libraries loaded once (arm-master --serve).
    pub fn restart_with(&mut self, plant_params: &[(String, String)]) -> Result<(), String> {
        self.user_plant_params = by_plant_names(&self.bindings, plant_params)?;
        self.restart()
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
                &self.user_plant_params,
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
        if let Some(f) = &self.meas_factors {
            self.y.iter_mut().zip(f).for_each(|(y, f)| *y /= f);
        }
        if jacobi {
            self.read_command()?;
        }
        self.controller.set_reals(&self.meas_in, &self.y)?;
        if !jacobi {
            self.read_command()?;
        }
        match &self.cmd_factors {
            None => self.plant.set_reals(&self.cmd_in, &self.u),
            Some(f) => {
                for ((p, u), f) in self.u_plant.iter_mut().zip(&self.u).zip(f) {
                    *p = u * f;
                }
                self.plant.set_reals(&self.cmd_in, &self.u_plant)
            }
        }
    }

    fn read_command(&mut self) -> Result<(), String> {
        self.controller.get_reals(&mut self.cmd_out, &mut self.u)
    }

    /// fmi2DoStep or fmi3DoStep(t, h) on the plant (a Model Exchange plant integrated from t to
    /// t + h), then on the controller.
    pub fn step(&mut self, t: f64, h: f64) -> Result<(), String> {
        self.plant.do_step(t, h)?;
        self.controller.do_step(t, h)
    }
}
