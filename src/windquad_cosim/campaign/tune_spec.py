"""The [tune] table of an experiment (`windquad tune`, campaign/tune.py), read and checked:

    [tune]
    objective = "max_pos_error_ss"   # a runs.parquet metric, or a list of them (multi-objective)
    direction = "minimize"           # or "maximize"; a list with one per objective
    aggregate = "max"                # how a trial combines the design's runs: max | mean | min | quantile
    quantile = 0.9                   # aggregate = "quantile": which
    constraints = ["saturation_fraction <= 0.05"]   # each over the worst run of the trial
    trials = 24
    sampler = "tpe"                  # tpe | cmaes | nsga2 | random
    seed = 0
    heldout_seeds = [101, 102]       # after the tuning: best against the defaults on these seeds
    seed_parameter = "wind.seed"     # what the held-out seeds set (default wind.seed)
    [tune.parameters]                # "comp.param" = [low, high], or a table:
    "controller.K_p_x" = [0.2, 4.0]
    "controller.K_s_x" = {low = 0.1, high = 10.0, log = true}
    "controller.discretisation" = {choices = [0, 1]}     # or {low = 1, high = 5, integer = true}
    [tune.links]                     # "comp.param" = "tuned key": set alike in every run
    "controller.K_p_y" = "controller.K_p_x"

The experiment's design is the set of conditions the values must hold under: every
trial runs every design point."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

from ..master.system import BOOLEAN, INTEGER, NUMBER, SCALAR, STRING, AnyOf, ListOf, MapOf, Table

AGGREGATES = ("max", "mean", "min", "quantile")
SAMPLERS = ("tpe", "cmaes", "nsga2", "random")
DIRECTIONS = ("minimize", "maximize")
SEED_LIMIT = 2**31
_CONSTRAINT = re.compile(r"^\s*(.+?)\s*(<=|>=)\s*([-+0-9.eE]+|inf)\s*$")

NAMES = AnyOf((STRING, ListOf(STRING)), "a string or a list of strings")
RANGE = AnyOf((ListOf(NUMBER, "[low, high] numbers"),
               Table({"low": NUMBER, "high": NUMBER, "log": BOOLEAN, "integer": BOOLEAN,
                      "choices": ListOf(SCALAR, "values")})),
              "[low, high] or a table {low, high, log, integer} or {choices = [...]}")
TUNE = Table({
    "objective": NAMES, "direction": NAMES, "aggregate": STRING, "quantile": NUMBER,
    "constraints": ListOf(STRING, "'metric <= number' texts"), "trials": INTEGER, "sampler": STRING,
    "seed": INTEGER, "heldout_seeds": ListOf(INTEGER, "seeds"), "seed_parameter": STRING,
    "parameters": MapOf(RANGE, "'comp.param' ranges"), "links": MapOf(STRING, "tuned 'comp.param' names"),
})


@dataclass(frozen=True)
class Parameter:
    key: str                     # comp.param
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple | None = None

    def suggest(self, trial) -> Any:
        """The trial's value (Optuna's suggest_*)."""
        if self.choices is not None:
            return trial.suggest_categorical(self.key, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.key, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.key, float(self.low), float(self.high), log=self.log)


@dataclass(frozen=True)
class Constraint:
    metric: str
    op: str                      # "<=" or ">="
    bound: float

    def __str__(self) -> str:
        return f"{self.metric} {self.op} {self.bound:g}"

    def violation(self, values: list[float]) -> float:
        """Optuna's constraint value over a trial's runs (<= 0: met): the worst run decides."""
        if self.op == "<=":
            return max(values) - self.bound
        return self.bound - min(values)


@dataclass
class TuneSpec:
    parameters: dict[str, Parameter]
    objectives: list[str]
    directions: list[str]
    aggregate: str = "max"
    quantile: float = 0.9
    constraints: list[Constraint] = field(default_factory=list)
    trials: int = 20
    sampler: str = "tpe"
    seed: int = 0
    heldout_seeds: list[int] = field(default_factory=list)
    seed_parameter: str = "wind.seed"
    links: dict[str, str] = field(default_factory=dict)

    @property
    def metrics(self) -> list[str]:
        return list(dict.fromkeys([*self.objectives, *(c.metric for c in self.constraints)]))

    def combine(self, values: list[float]) -> float:
        """One trial's objective from its runs' values (aggregate)."""
        import numpy as np

        if self.aggregate == "quantile":
            return float(np.quantile(values, self.quantile))
        return float({"max": np.max, "mean": np.mean, "min": np.min}[self.aggregate](values))

    def describe(self) -> str:
        how = f"the {self.quantile:g} quantile" if self.aggregate == "quantile" else f"the {self.aggregate}"
        return f"{how} over the design's conditions"


def _names(raw: Any) -> list[str]:
    return [raw] if isinstance(raw, str) else list(raw)


def read_tune(raw: dict | None, problems: list[str]) -> TuneSpec | None:
    """The [tune] table as a TuneSpec; each problem appended naming the key."""
    if not raw:
        problems.append("the experiment has no [tune] table: `windquad tune` needs [tune] with objective and "
                        "[tune.parameters] (docs/tune.md)")
        return None
    problems += TUNE.problems(raw, "tune")
    if problems:
        return None
    objectives = _names(raw.get("objective", []))
    if not objectives:
        problems.append("tune.objective: name a metric of runs.parquet (or a list of them), e.g. "
                        "\"max_pos_error_ss\"")
    directions = _names(raw.get("direction", "minimize"))
    if len(directions) == 1 and len(objectives) > 1:
        directions = directions * len(objectives)
    if len(directions) != len(objectives):
        problems.append(f"tune.direction: {len(directions)} directions for {len(objectives)} objectives")
    problems += [f"tune.direction '{d}': expected one of {', '.join(DIRECTIONS)}" for d in directions
                 if d not in DIRECTIONS]
    aggregate = raw.get("aggregate", "max")
    if aggregate not in AGGREGATES:
        problems.append(f"tune.aggregate '{aggregate}': expected one of {', '.join(AGGREGATES)}")
    quantile = float(raw.get("quantile", 0.9))
    if not 0.0 <= quantile <= 1.0:
        problems.append(f"tune.quantile = {quantile:g}: expected a number in [0, 1]")
    sampler = raw.get("sampler", "nsga2" if len(objectives) > 1 else "tpe")
    if sampler not in SAMPLERS:
        problems.append(f"tune.sampler '{sampler}': expected one of {', '.join(SAMPLERS)}")
    elif sampler == "cmaes" and len(objectives) > 1:
        problems.append("tune.sampler 'cmaes' optimises one objective; use nsga2 (or tpe, random) for several")
    trials = raw.get("trials", 20)
    if trials < 1:
        problems.append(f"tune.trials = {trials}: expected at least 1")
    seed = raw.get("seed", 0)
    if not 0 <= seed < SEED_LIMIT:  # Optuna's samplers take 0 .. 2**32 - 1, and a resumed study adds its trials
        problems.append(f"tune.seed = {seed}: expected a whole number in [0, {SEED_LIMIT})")
    constraints = []
    for text in raw.get("constraints", []):
        m = _CONSTRAINT.match(text)
        if not m:
            problems.append(f"tune.constraints '{text}': expected 'metric <= number' or 'metric >= number'")
        else:
            try:  # the pattern lets through '...' or 'e', which are no number
                bound = float(m.group(3))
            except ValueError:
                problems.append(f"tune.constraints '{text}': '{m.group(3)}' is not a number; expected "
                                "'metric <= number' or 'metric >= number'")
                continue
            constraints.append(Constraint(m.group(1), m.group(2), bound))
    parameters = {}
    for key, spec in (raw.get("parameters") or {}).items():
        p = _parameter(key, spec, problems)
        if p is not None:
            parameters[key] = p
    if not raw.get("parameters"):
        problems.append("tune.parameters is empty: give a range per key, e.g. \"controller.K_p_x\" = [0.2, 4.0]")
    links = dict(raw.get("links") or {})
    problems += [f"tune.links.\"{k}\" = '{v}': '{v}' is not a key of tune.parameters" for k, v in links.items()
                 if v not in (raw.get("parameters") or {})]  # a key whose range is wrong: said above
    problems += [f"tune.links.\"{k}\": it is tuned itself (tune.parameters)" for k in links if k in parameters]
    if problems:
        return None
    return TuneSpec(parameters=parameters, objectives=objectives, directions=directions, aggregate=aggregate,
                    quantile=quantile, constraints=constraints, trials=int(trials), sampler=sampler,
                    seed=int(raw.get("seed", 0)), heldout_seeds=list(raw.get("heldout_seeds", [])),
                    seed_parameter=str(raw.get("seed_parameter", "wind.seed")), links=links)


def _parameter(key: str, spec: Any, problems: list[str]) -> Parameter | None:
    where = f"tune.parameters.\"{key}\""
    if isinstance(spec, list):
        spec = {"low": spec[0], "high": spec[1]} if len(spec) == 2 else None
        if spec is None:
            problems.append(f"{where}: expected [low, high]")
            return None
    if "choices" in spec:
        if set(spec) - {"choices"} or not spec["choices"]:
            problems.append(f"{where}: {{choices = [...]}} takes a non-empty list and nothing else")
            return None
        return Parameter(key, choices=tuple(spec["choices"]))
    low, high = spec.get("low"), spec.get("high")
    if low is None or high is None:
        problems.append(f"{where}: needs low and high")
        return None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        problems.append(f"{where}: low {low} must be below high {high}, both finite")
        return None
    log, integer = bool(spec.get("log", False)), bool(spec.get("integer", False))
    if log and low <= 0:
        problems.append(f"{where}: a log scale needs low > 0, got {low}")
        return None
    if integer and (int(low) != low or int(high) != high):
        problems.append(f"{where}: an integer range needs whole low and high, got [{low}, {high}]")
        return None
    return Parameter(key, float(low), float(high), log, integer)
