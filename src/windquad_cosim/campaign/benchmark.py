"""The controller benchmark (experiments/controller_benchmark.toml): every controller
over the paper's scenarios, on each plant, as one campaign per plant and scenario.

    [benchmark]
    name = "controller_benchmark"
    controllers = ["@fmus/controller", ...]      # as --controller takes them
    seeds = 10                                    # replicates of a scenario with seeds = true
    plants = { kinematic = "benchmark/kinematic.toml", ... }   # experiment files: the plant and the base wind
    [short]                                       # --short: a few seconds of runs
    seeds = 3
    plants = ["kinematic"]
    stop_time = 12.0                              # every scenario's, applied last
    set = { "wind.t_change" = 6.0 }               # under each scenario's own values
    [[scenario]]
    name = "line_static"
    title = "..."
    seeds = false
    [scenario.set]                                # comp.param / master.X values on the plant's file
    "reference.shape" = 0

A plant x scenario campaign's design is the controllers (`controller.fmu`, and
`kinematic_controller.fmu` with it in the twin wiring) crossed with the seeds
(`wind.seed` = 1 ... seeds). A
controller with values of its own (a controller settings file) cannot share that
design: it gets a campaign of its own per plant and scenario (`--controller`)."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import SystemDescriptionError
from ..master.system import merge, read_toml
from .controllers import ControllerSetting, controller_setting
from .experiment import EXPERIMENT, Experiment, _nested, load_experiment

SEED_PARAMETER = "wind.seed"


@dataclass(frozen=True)
class Scenario:
    name: str
    title: str
    values: dict[str, Any]
    seeds: bool = False


@dataclass
class Benchmark:
    name: str
    source: Path
    controllers: list[str]
    seeds: int
    plants: dict[str, Path]
    scenarios: list[Scenario]
    short: dict[str, Any] = field(default_factory=dict)


@dataclass
class Entry:
    """One campaign of the benchmark: a plant, a scenario and the controllers it flies."""
    plant: str
    scenario: Scenario
    experiment: Experiment
    controllers: list[str]          # their names, in the design's order


def read_benchmark(path: Path | str) -> Benchmark:
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SystemDescriptionError([f"cannot read the benchmark: {exc}"], str(path)) from None
    head = raw.get("benchmark")
    problems = []
    if not isinstance(head, dict):
        raise SystemDescriptionError(["no [benchmark] table (name, controllers, seeds, plants)"], str(path))
    controllers = head.get("controllers")
    if not isinstance(controllers, list) or not controllers or not all(isinstance(c, str) for c in controllers):
        problems.append("benchmark.controllers must be a non-empty list of controllers (@fmus/NAME or paths)")
    plants = head.get("plants")
    if not isinstance(plants, dict) or not plants:
        problems.append("benchmark.plants must be a table: plant name = experiment file")
        plants = {}
    seeds = head.get("seeds", 10)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        problems.append(f"benchmark.seeds must be a positive integer, got {seeds!r}")
    scenarios = []
    for i, s in enumerate(raw.get("scenario") or []):
        if not isinstance(s, dict) or not isinstance(s.get("name"), str):
            problems.append(f"scenario {i}: needs a name")
            continue
        values = s.get("set", {})
        if not isinstance(values, dict):
            problems.append(f"scenario {s['name']}: set must be a table of comp.param = value")
            values = {}
        scenarios.append(Scenario(s["name"], str(s.get("title", s["name"])), dict(values), bool(s.get("seeds"))))
    if not scenarios:
        problems.append("no [[scenario]]")
    names = [s.name for s in scenarios]
    problems += [f"scenario {n}: named twice (each scenario is a campaign folder of its name)"
                 for n in dict.fromkeys(n for n in names if names.count(n) > 1)]
    problems += [f"benchmark.plants.{k} = {v!r}: expected the path of an experiment file" for k, v in plants.items()
                 if not isinstance(v, str)]
    short = raw.get("short") or {}
    stop = short.get("stop_time") if isinstance(short, dict) else None
    if not isinstance(short, dict):
        problems.append("[short] must be a table (seeds, plants, stop_time, set)")
    elif stop is not None and (isinstance(stop, bool) or not isinstance(stop, (int, float)) or not stop > 0):
        problems.append(f"short.stop_time must be a positive number of seconds, got {stop!r}")
    if isinstance(short, dict):
        problems += _short_problems(short, plants)
    if problems:
        raise SystemDescriptionError(problems, str(path))
    return Benchmark(name=str(head.get("name", path.stem)), source=path, controllers=list(controllers),
                     seeds=seeds, plants={k: (path.parent / v).resolve() for k, v in plants.items()},
                     scenarios=scenarios, short=dict(raw.get("short") or {}))


def _short_problems(short: dict, plants: dict) -> list[str]:
    """[short]'s seeds, plants and set, checked here: they are used only after every campaign
    is built, where a wrong type would end in a traceback."""
    problems = []
    seeds = short.get("seeds", 3)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        problems.append(f"short.seeds must be a positive integer, got {seeds!r}")
    names = short.get("plants", list(plants))
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        problems.append(f"short.plants must be a list of plant names (of benchmark.plants), got {names!r}")
    else:
        problems += [f"short.plants: {n!r} is not a plant of benchmark.plants ({', '.join(plants)})"
                     for n in names if n not in plants]
    if not isinstance(short.get("set", {}), dict):
        problems.append(f"short.set must be a table of comp.param = value, got {short['set']!r}")
    return problems


def _with_values(data: dict, values: dict[str, Any]) -> dict:
    for key, value in values.items():
        data = merge(data, _nested(key, value))
    return data


def benchmark_entries(bench: Benchmark, extra: list[ControllerSetting] = (), short: bool = False,
                      only: list[str] | None = None) -> list[Entry]:
    """The campaigns of the benchmark (every one loaded and checked before any runs)."""
    settings = [controller_setting(c if c.startswith("@") else str((bench.source.parent / c).resolve()))
                for c in bench.controllers] + list(extra)
    names = [s.name for s in settings]
    twice = [n for n in dict.fromkeys(names) if names.count(n) > 1]
    if twice:  # the tables and figures tell the controllers apart by name
        raise SystemDescriptionError([f"controller {n} is given more than once "
                                      f"({', '.join(s.given for s in settings if s.name == n)}): give each "
                                      "controller once, or a settings .toml with a name = of its own"
                                      for n in twice], str(bench.source))
    plain = [s for s in settings if not s.parameters and not s.design]
    own = [s for s in settings if s.parameters or s.design]
    seeds = int(bench.short.get("seeds", 3)) if short else bench.seeds
    plants = bench.short.get("plants", list(bench.plants)) if short else list(bench.plants)
    entries = []
    for plant in plants:
        base = read_toml(bench.plants[plant], EXPERIMENT)
        twin = "kinematic_controller" in base.get("components", {})
        for scenario in bench.scenarios:
            if only and scenario.name not in only:
                continue
            data = copy.deepcopy(base)
            if short:
                data = _with_values(data, bench.short.get("set", {}))
            data = _with_values(data, scenario.values)
            if short and "stop_time" in bench.short:
                data = _with_values(data, {"master.stop_time": bench.short["stop_time"]})
            name = f"{plant}-{scenario.name}"
            data["campaign"] = {"name": name, "description": f"{bench.name}: {scenario.title} ({plant})"}
            seed_values = {SEED_PARAMETER: list(range(1, seeds + 1))} if scenario.seeds else {}
            if plain:
                data["design"] = {"method": "grid",
                                  "values": {"controller.fmu": [s.fmu for s in plain], **seed_values},
                                  **({"links": {"kinematic_controller.fmu": "controller.fmu"}} if twin else {})}
                entries.append(Entry(plant, scenario, load_experiment(bench.plants[plant], data=data),
                                     [s.name for s in plain]))
            for setting in own:  # values of its own: a campaign of its own, the same scenario
                alone = {k: v for k, v in data.items() if k != "design"}
                if seed_values:
                    alone["design"] = {"method": "grid", "values": dict(seed_values)}
                alone["campaign"] = {**data["campaign"], "name": f"{name}--{setting.name}"}
                entries.append(Entry(plant, scenario, load_experiment(bench.plants[plant], controller=setting,
                                                                      data=alone), [setting.name]))
    return entries
