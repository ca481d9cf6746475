"""The [tune] table of a scenario (scenarios/README.md, docs/model.md §17): what `armsim tune`
minimises, over which seeds, within which limits and over which parameters, read and checked
once; and the two references a tuned result is held against, the scenario's own weights and
Bryson's rule."""

from __future__ import annotations

import difflib
import math
import re
from dataclasses import dataclass, fields

import numpy as np

from armsim.run import Merit
from armsim.scenario import RESERVED, ParameterTable, Scenario, ScenarioError

# The figures of merit a tuning objective or constraint may name (armsim.run.Merit).
FIGURES = tuple(f.name for f in fields(Merit) if f.name != "finite")
# How the seeds' values of the objective become one number: the largest, the mean, or a quantile
# "pNN" (p90: the value 90 % of the seeds stay at or below).
QUANTILE = re.compile(r"p(\d+(?:\.\d+)?)")
SAMPLERS = ("cmaes", "random", "nsga2")
# The keys of [tune] and their defaults (None: required, or derived where said).
KEYS = {
    "objective": None,
    "objectives": None,
    "over_seeds": "max",
    "seeds": 8,
    "held_out": 20,
    "held_out_first_seed": None,
    "noise": False,
    "trials": 200,
    "sampler": None,
    "sampler_seed": 1,
    "space": None,
    "constraints": {},
}
# The reference's timing a space may search: the quintic's duration (thesis: the actuators' speed
# is set through the path planning).
TIMING = "t_final"
# Searched uniformly; every other parameter log-uniformly (weights span decades).
LINEAR = (TIMING,)
# Weights of the observer, which a scenario without it does not use.
OBSERVER = ("Q_obs", "R_obs")
# The motors' constants: the controller's model in motor mode only (docs/model.md §7).
MOTOR_ONLY = ("b_v", "J_m", "K_m", "K_g", "R_a", "L_a", "N_gear", "V_max", "i_peak")
# Parameters of a feature the scenario may turn off: the feature's switch.
SWITCHED = {"i_peak": "limit_current", "T_dist": "estimate_disturbance"}


@dataclass(frozen=True)
class Dimension:
    """One searched number: its FMI name (`Q[2]`, `t_final`), the [tune.space] key it comes from,
    its bounds, whether log-uniform, and the scenario's own value."""

    name: str
    key: str
    low: float
    high: float
    log: bool
    own: float

    @property
    def reference(self) -> bool:
        """Whether it is a [reference] start value rather than a [controller] one."""
        return self.name == TIMING


@dataclass(frozen=True)
class TuneSpec:
    objectives: tuple[str, ...]
    over_seeds: str
    seeds: tuple[int, ...]
    held_out: tuple[int, ...]
    noise: bool
    trials: int
    sampler: str
    sampler_seed: int
    space: tuple[Dimension, ...]
    constraints: dict[str, float]

    def aggregate(self, values) -> float:
        """The seeds' values as one number (`over_seeds`)."""
        values = np.asarray(values, dtype=float)
        if self.over_seeds == "max":
            return float(values.max())
        if self.over_seeds == "mean":
            return float(values.mean())
        return float(np.quantile(values, float(QUANTILE.fullmatch(self.over_seeds)[1]) / 100))

    def own(self) -> dict[str, float]:
        """The scenario's own values of the searched parameters: the first trial."""
        return {d.name: d.own for d in self.space}


def _fail(s: Scenario, key: str, message: str):
    raise ScenarioError(f"{s.path}: [tune] {key}: {message}")


def _close(word: str, choices) -> str:
    """A hint at the name meant: the closest spelling, else one that holds the word
    ("energy": electrical_energy)."""
    close = difflib.get_close_matches(word, list(choices), n=1)
    close = close or [c for c in choices if word and word.lower() in c.lower()][:1]
    return f" (did you mean {close[0]!r}?)" if close else ""


def _figure(s: Scenario, key: str, name) -> str:
    if not isinstance(name, str) or name not in FIGURES:
        hint = _close(str(name), FIGURES)
        _fail(s, key, f"{name!r} is not a figure of merit{hint}; one of {', '.join(FIGURES)}")
    if (why := figure_does_not_apply(s, name)) is not None:
        _fail(s, key, f"{name} does not apply to this scenario: {why}")
    return name


def figure_does_not_apply(s: Scenario, name: str) -> str | None:
    """Why a figure of merit is NaN in every run of the scenario (armsim.run.merit), or None."""
    if name == "set_point_settling_time" and s.reference_kind != "fixed_point":
        return "it is a fixed point's ([reference] kind = 'fixed_point')"
    if name == "estimation_settling_time" and not s.uses_observer:
        return "the scenario runs without the observer"
    if name == "saturated_fraction" and s.mode != "motor":
        return "it is motor mode's"
    if name == "late_tracking_error" and s.late_from > s.stop_time:
        return f"[merit] late_from = {s.late_from:g} s is after the run's end ({s.stop_time:g} s)"
    if name in ("energy_dissipated", "max_energy_rise"):
        return "it is the open loop's"
    return None


def _integer(s: Scenario, key: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        _fail(s, key, f"expected an integer of at least {low}, got {value!r}")
    return value


def _bounds(s: Scenario, key: str, value) -> tuple[float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    ):
        _fail(s, f"space {key}", f"expected [low, high], got {value!r}")
    low, high = map(float, value)
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        _fail(s, f"space {key}", f"expected finite bounds with low < high, got [{low:g}, {high:g}]")
    return low, high


def _elements(s: Scenario, key: str, table: ParameterTable) -> list[str]:
    """The FMI names a [tune.space] key searches: a vector's elements one by one (an element
    `Q_obs[2]` alone), R_obs's of the measured states only (the controller ignores the others)."""
    base, bracket, _ = key.partition("[")
    if base == TIMING:
        if bracket:
            _fail(s, f"space {key}", f"{TIMING} is one number: name it {TIMING!r}")
        if s.reference_kind == "fixed_point":
            _fail(s, f"space {key}", "a fixed point has no quintic to time ([reference] kind)")
        return [TIMING]
    if base in RESERVED:
        _fail(s, f"space {key}", f"set by the runner, not searched; use {RESERVED[base]}")
    if base not in table.arrays:
        _fail(s, f"space {key}", f"SdreController has no parameter {base!r}{_close(base, table.arrays)}")
    variables = table.arrays[base]
    if variables[0].causality != "parameter" or variables[0].type != "Real":
        _fail(s, f"space {key}", f"{base} is not a real parameter: only numbers are searched")
    if base in OBSERVER and not s.uses_observer:
        why = "the scenario runs without the observer (use_observer = false): its weights do nothing"
        _fail(s, f"space {key}", why)
    if base in MOTOR_ONLY and s.mode == "torque":
        why = f"in torque mode the controller's model is the bare arm (docs/model.md §7): {base} does nothing"
        _fail(s, f"space {key}", why)
    if base in SWITCHED and not own_value(s, table, SWITCHED[base]):
        _fail(s, f"space {key}", f"the scenario turns {SWITCHED[base]} off, which {base} is for")
    names = [v.name for v in variables]
    if bracket:
        if key not in names:
            _fail(s, f"space {key}", f"{base} has the elements {names[0]} to {names[-1]}")
        names = [key]
    if base == "R_obs":
        measured = [n for n in names if own_value(s, table, "measured" + n.removeprefix("R_obs"))]
        if not measured:
            why = "weights only unmeasured states ([controller] measured), which the controller ignores"
            _fail(s, f"space {key}", why)
        names = measured
    return names


def own_value(s: Scenario, table: ParameterTable, name: str):
    """The scenario's value of a controller start value (a [controller] parameter or a
    [reference] one), else the controller's default."""
    given = {**s.controller, **s.reference}
    return given[name] if name in given else table.starts[name]


def _space(s: Scenario, data, table: ParameterTable) -> tuple[Dimension, ...]:
    if not isinstance(data, dict) or not data:
        _fail(s, "space", "expected a table of parameter = [low, high], at least one")
    out = []
    for key, value in data.items():
        low, high = _bounds(s, key, value)
        names = _elements(s, key, table)
        log = key not in LINEAR
        if log and low <= 0:
            _fail(s, f"space {key}", f"searched log-uniformly, so its bounds must be > 0 (got low = {low:g})")
        if key == TIMING:
            t_start = float(own_value(s, table, "t_start"))
            if not t_start < low or high > s.stop_time:
                _fail(
                    s,
                    f"space {key}",
                    f"the quintic's end must lie after t_start = {t_start:g} s and within the run's "
                    f"{s.stop_time:g} s, got [{low:g}, {high:g}]",
                )
        variable = table.arrays[key.partition("[")[0]][0] if key != TIMING else None
        if variable is not None and variable.max is not None and high > float(variable.max):
            _fail(s, f"space {key}", f"above the parameter's maximum {float(variable.max):g}")
        if variable is not None and variable.min is not None and low < float(variable.min):
            _fail(s, f"space {key}", f"below the parameter's minimum {float(variable.min):g}")
        for name in names:
            if name in (d.name for d in out):
                _fail(s, f"space {key}", f"{name} is searched twice: name it in one key of [tune.space]")
            own = float(own_value(s, table, name))
            if not low <= own <= high:
                _fail(
                    s,
                    f"space {key}",
                    f"the scenario's own {name} = {own:g} is outside [{low:g}, {high:g}]: the search starts "
                    "from the scenario's own values, so widen the bounds to include it",
                )
            out.append(Dimension(name, key, low, high, log, own))
    return tuple(out)


def read(s: Scenario, controller_fmu) -> TuneSpec:
    """The scenario's [tune] table, checked: ScenarioError naming the key where it is wrong."""
    data = s.tune
    if data is None:
        raise ScenarioError(f"{s.path}: no [tune] table: `armsim tune` needs one (scenarios/README.md)")
    if not isinstance(data, dict):
        raise ScenarioError(f"{s.path}: [tune]: expected a table")
    if s.loop != "closed":
        _fail(s, "", "tuning needs a closed loop (this scenario is open)")
    for key in data:
        if key not in KEYS:
            _fail(s, key, f"not a key of [tune]{_close(key, KEYS)}; the keys are {', '.join(KEYS)}")
    options = {**KEYS, **data}
    if ("objective" in data) == ("objectives" in data):
        _fail(s, "objective", 'give one objective (objective = "...") or two (objectives = ["...", "..."])')
    if "objective" in data:
        objectives = (_figure(s, "objective", data["objective"]),)
    else:
        given = data["objectives"]
        if not isinstance(given, list) or len(given) != 2 or given[0] == given[1]:
            _fail(s, "objectives", f"expected two different figures of merit, got {given!r}")
        objectives = tuple(_figure(s, "objectives", name) for name in given)
    over = options["over_seeds"]
    if over not in ("max", "mean"):
        match = QUANTILE.fullmatch(over) if isinstance(over, str) else None
        if match is None or not 0 <= float(match[1]) <= 100:
            _fail(s, "over_seeds", f'expected "max", "mean" or a quantile "p0" to "p100" (p90), got {over!r}')
    n_seeds = _integer(s, "seeds", options["seeds"], 1)
    n_held = _integer(s, "held_out", options["held_out"], 0)
    first = s.sweep.first_seed
    seeds = tuple(range(first, first + n_seeds))
    held_first = options["held_out_first_seed"]
    held_first = seeds[-1] + 1 if held_first is None else _integer(s, "held_out_first_seed", held_first, 0)
    held_out = tuple(range(held_first, held_first + n_held))
    if set(seeds) & set(held_out):
        _fail(
            s,
            "held_out_first_seed",
            f"the held-out seeds {held_out[0]}..{held_out[-1]} overlap the tuning seeds"
            f" {seeds[0]}..{seeds[-1]}"
            " ([sweep] first_seed and [tune] seeds): a result is judged on seeds it was not tuned on",
        )
    noise = options["noise"]
    if not isinstance(noise, bool):
        _fail(s, "noise", f"expected true or false, got {noise!r}")
    if noise and s.sweep.noise_q_std == 0 and s.sweep.noise_qd_std == 0:
        _fail(s, "noise", "the [sweep] table sets no noise: give [sweep] noise_q_std or noise_qd_std")
    default_sampler = "cmaes" if len(objectives) == 1 else "nsga2"
    sampler = options["sampler"] or default_sampler
    if sampler not in SAMPLERS:
        _fail(s, "sampler", f"expected one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if (sampler == "nsga2") != (len(objectives) == 2) and sampler != "random":
        what = "two objectives" if sampler == "nsga2" else "one objective"
        _fail(s, "sampler", f"{sampler} is for {what}; this [tune] table has {len(objectives)}")
    constraints = options["constraints"]
    if not isinstance(constraints, dict):
        _fail(s, "constraints", "expected a table of figure of merit = upper bound")
    bounds = {}
    for name, bound in constraints.items():
        _figure(s, f"constraints {name}", name)
        if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound):
            why = f"expected a finite number (the figure's upper bound), got {bound!r}"
            _fail(s, f"constraints {name}", why)
        bounds[name] = float(bound)
    return TuneSpec(
        objectives=objectives,
        over_seeds=over,
        seeds=seeds,
        held_out=held_out,
        noise=noise,
        trials=_integer(s, "trials", options["trials"], 1),
        sampler=sampler,
        sampler_seed=_integer(s, "sampler_seed", options["sampler_seed"], 0),
        space=_space(s, options["space"], ParameterTable(controller_fmu)),
        constraints=bounds,
    )


def bryson(s: Scenario, controller_fmu) -> tuple[dict[str, float], str] | None:
    """Bryson's rule for Q and R (docs/model.md §17): Q_ii = 1/x_max,i², R_jj = 1/u_max,j², with
    x_max the reference's excursion |q_goal − q_start| and its quintic's peak speed
    15/8 · excursion / (t_final − t_start) (a joint that does not move takes the largest joint's),
    u_max the controller's tau_peak (R weights the feedback torque v of docs/model.md §7 in both
    modes). The observer keeps the scenario's weights. Returns the weights by FMI name and how
    they were made; None for a reference Bryson's rule has no excursion of (a fixed point, a
    Cartesian goal)."""
    if s.reference_kind != "quintic":
        return None
    table = ParameterTable(controller_fmu)
    vector = lambda base: np.array([float(own_value(s, table, f"{base}[{k}]")) for k in range(1, 4)])  # noqa: E731
    excursion = np.abs(vector("q_goal") - vector("q_start"))
    if excursion.max() == 0:
        return None
    excursion = np.where(excursion > 0, excursion, excursion.max())
    duration = float(own_value(s, table, "t_final")) - float(own_value(s, table, "t_start"))
    speed = 15 / 8 * excursion / duration
    u_max = vector("tau_peak")
    weights = {}
    for k in range(3):
        weights[f"Q[{2 * k + 1}]"] = float(1 / excursion[k] ** 2)
        weights[f"Q[{2 * k + 2}]"] = float(1 / speed[k] ** 2)
        weights[f"R[{k + 1}]"] = float(1 / u_max[k] ** 2)
    how = (
        f"Q from the excursion {', '.join(f'{x:.4g}' for x in excursion)} rad and the peak speed "
        f"{', '.join(f'{v:.4g}' for v in speed)} rad/s, R from tau_peak {', '.join(f'{u:g}' for u in u_max)}"
    )
    return weights, how
