"""Benchmark: the project's master against a naive fmpy loop and libcosim.

    make bench        # = python -m windquad_cosim.bench.master
    python -m windquad_cosim.bench.master [--stop-time 60] [--step 0.001] [--repeat 3] [--out BENCHMARKS.md]

One run, the same FMUs (the project's FMI 2.0 build), the straight-line
scenario (experiments/straight_line.toml) with the controller's sample period
h_c set to the communication step, so every component steps every step.
Nothing is recorded: the master runs with record=False and the final state is
read once after the loop. All loops run once, untimed, on a short run first
(the first Simulation.run() of a process pays pyarrow's one-time set-up, some
0.2-0.4 s, in Simulation.table()); then every loop runs --repeat times,
interleaved, and the best, median and worst are reported, with ratios best
against best. Microseconds per communication step, stepping loop only.

  master-gauss-seidel / master-jacobi
      windquad_cosim.master.execution.Simulation: Simulation.run() after an untimed
      Simulation.initialize().
  floor-gauss-seidel / floor-jacobi
      exactly the master's C calls (fmi2SetReal on each component's input
      port, fmi2DoStep, fmi2GetReal on its output port: the same C functions
      and argument tuples of the Simulation's own plan, the same order and
      time arithmetic) on a freshly
      initialised Simulation, and nothing else: no value moved, no status
      checked, no observer. The inputs therefore keep their initial values;
      the FMUs' arithmetic does not depend on them (no iteration, no
      branches that matter). FMU time := floor (ctypes call cost included,
      which no Python master avoids); master overhead := master - floor.
  call-cost
      the floor's 10 calls per step, each replaced by fmi2GetReal with nvr = 0:
      the ctypes calls alone; floor - call-cost = the FMUs' own work.
  naive-fmpy
      fmpy's FMU2Slave as a user writes it: per step, per component in the
      master's Gauss-Seidel order, one getReal on the source and one setReal
      on the target per connection, then doStep. Same wiring, parameters,
      initialisation and time arithmetic (t = start + n*h): it must end in
      exactly the master's state.
  libcosim / libcosim-pinned
      libcosimpy, CosimExecution.from_step_size (fixed step), the same FMU
      files, connections and start values. The first step (which runs
      libcosim's initialisation) is untimed; simulate_until(stop) is timed
      and divided by the remaining steps. No observer. libcosim steps its
      slaves on a worker thread pool, and on a small (virtual) machine its
      time depends on where those threads run, so it is also measured with
      the calling thread bound to one CPU while the execution is built
      (its workers inherit the binding). The final state comes from extra
      runs with a last-value observer (which reads every variable every
      step). libcosim exchanges values Jacobi-like: it is checked against
      master-jacobi, to a tolerance, as it computes the communication points
      in integer nanoseconds where the master computes start + n*h.
"""

from __future__ import annotations

import argparse
import ctypes
import datetime as _dt
import math
import os
import platform
import re
import shlex
import shutil
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..master.component import REAL_TYPES, unpack
from ..master.execution import Simulation
from ..master.system import SystemSpec, load_system
from ..paths import REPO_ROOT

DEFAULT_SYSTEM = REPO_ROOT / "experiments" / "straight_line.toml"
DEFAULT_OUT = REPO_ROOT / "BENCHMARKS.md"
STATE = ("plant.x", "plant.y", "plant.psi", "plant.r")
BEGIN, END = "<!-- bench:master -->", "<!-- /bench:master -->"
# Master and naive fmpy loop make the same floating-point operations in the
# same order: they must agree bit for bit. libcosim computes the communication
# points as integer nanoseconds / 1e9 where the master computes n * h, which
# can differ in the last bit; so it is compared with a tolerance.
LIBCOSIM_ATOL = 1e-9  # m (or rad, rad/s)


@dataclass
class Timing:
    """One loop's measurement: wall seconds of the stepping loop over `steps` steps."""

    name: str
    seconds: float
    steps: int
    state: dict[str, float] = field(default_factory=dict)

    @property
    def us_per_step(self) -> float:
        return 1e6 * self.seconds / self.steps


def make_spec(system: Path | str = DEFAULT_SYSTEM, stop_time: float = 60.0, step: float = 1e-3,
              algorithm: str = "gauss-seidel") -> SystemSpec:
    """The scenario with the master's step, stop time and algorithm, and the
    controller sampling every step (h_c = step). FMI 2.0 build."""
    spec = load_system(system, {"master.stop_time": float(stop_time), "master.step": float(step),
                                "master.algorithm": algorithm, "controller.h_c": float(step)})
    for name, comp in spec.components.items():
        if unpack(comp.fmu).md.fmiVersion != "2.0":
            raise SystemExit(f"{system}: component {name} is not an FMI 2.0 FMU; the benchmark uses the 2.0 build")
    return spec


def _steps(spec: SystemSpec) -> int:
    return round((spec.master.stop_time - spec.master.start_time) / spec.master.step)


def _state_of(sim: Simulation) -> dict[str, float]:
    return {name: float(sim.get(name)) for name in STATE}


# -- 1. the project's master and its floor ---------------------------------------
def run_master(spec: SystemSpec) -> Timing:
    """Simulation.run() on an initialised Simulation, nothing recorded."""
    with Simulation(spec, record=False) as sim:
        sim.initialize()
        t0 = time.perf_counter()
        sim.run()
        seconds = time.perf_counter() - t0
        if sim.step_index != _steps(spec):
            raise RuntimeError(f"master stopped after {sim.step_index} steps: {sim.exit_reason} {sim.exit_message}")
        return Timing(f"master-{spec.master.algorithm}", seconds, sim.step_index, _state_of(sim))


def _floor_plan(sim: Simulation) -> list[tuple]:
    """Per component in the master's order: (set function, its arguments or
    None, doStep function, its arguments, its time argument, get function, its
    arguments): the very C calls and argument tuples of the Simulation's plan."""
    plan = []
    for slot, comp, _span, values, _src, set_fn, set_args, step_fn, step_args, t_arg, get_fn, get_args, _ \
            in sim._plan:
        assert comp.version == "2.0" and slot.multiple == 1
        plan.append((set_fn, set_args if values is not None else None, step_fn, step_args, t_arg, get_fn, get_args))
    return plan


def run_floor(spec: SystemSpec) -> Timing:
    """The master's C calls and nothing else (see the module docstring)."""
    with Simulation(spec, record=False) as sim:
        sim.initialize()
        plan = _floor_plan(sim)
        jacobi = spec.master.algorithm == "jacobi"
        t_start, h, n_steps = sim.start_time, sim.h, _steps(spec)
        t0 = time.perf_counter()
        if jacobi:  # all inputs written, then all step and are read
            sets = [(f, a) for f, a, *_ in plan if a is not None]
            steps = [(step, sa, ta, get, ga) for _, _, step, sa, ta, get, ga in plan]
            for n in range(n_steps):
                t = t_start + n * h
                for f, a in sets:
                    f(*a)
                for step, sa, ta, get, ga in steps:
                    ta.value = t
                    step(*sa)
                    get(*ga)
        else:
            for n in range(n_steps):
                t = t_start + n * h
                for f, a, step, sa, ta, get, ga in plan:
                    if a is not None:
                        f(*a)
                    ta.value = t
                    step(*sa)
                    get(*ga)
        seconds = time.perf_counter() - t0
        return Timing(f"floor-{spec.master.algorithm}", seconds, n_steps)


def run_call_cost(spec: SystemSpec) -> Timing:
    """The floor's loop with each of its C calls replaced by fmi2GetReal with
    nvr = 0 (the FMU returns at once): what the ctypes calls themselves cost.
    floor - this = the FMUs' own work."""
    with Simulation(spec, record=False) as sim:
        sim.initialize()
        calls = []
        for _set_fn, set_args, _step_fn, _step_args, _t_arg, get_fn, get_args in _floor_plan(sim):
            empty = (get_args[0], get_args[1], ctypes.c_size_t(0), get_args[3])
            calls += [(get_fn, empty)] * ((1 if set_args is not None else 0) + 2)
        t_start, h, n_steps = sim.start_time, sim.h, _steps(spec)
        t0 = time.perf_counter()
        for n in range(n_steps):
            t = t_start + n * h  # noqa: F841 (the floor computes it too)
            for f, a in calls:
                f(*a)
        seconds = time.perf_counter() - t0
        return Timing("call-cost", seconds, n_steps)


# -- 2. a naive fmpy loop ---------------------------------------------------------
def _set_by_type(slave, var, value) -> None:
    if var.type in REAL_TYPES:
        slave.setReal([var.valueReference], [float(value)])
    elif var.type == "Integer":
        slave.setInteger([var.valueReference], [int(value)])
    elif var.type == "Boolean":
        slave.setBoolean([var.valueReference], [bool(value)])
    else:
        raise ValueError(f"{var.name}: type {var.type}")


def run_naive(spec: SystemSpec) -> Timing:
    """fmpy's FMU2Slave, one getReal + setReal per connection per step, in the
    master's Gauss-Seidel order (the order only; nothing else of the master)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    if spec.master.algorithm == "jacobi":
        raise ValueError("the naive loop is written in Gauss-Seidel order")
    order = Simulation(spec, record=False).order  # instantiates nothing
    m = spec.master
    t_start, h, n_steps = float(m.start_time), float(m.step), _steps(spec)
    tmp = tempfile.mkdtemp(prefix="windquad-bench-naive-")
    slaves, mds = {}, {}
    try:
        for name in order:
            path = str(spec.components[name].fmu)
            md = mds[name] = read_model_description(path)
            slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path, os.path.join(tmp, name)),
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            slave.instantiate()
            slaves[name] = slave
        variables = {name: {v.name: v for v in md.modelVariables} for name, md in mds.items()}
        for name, comp in spec.components.items():
            for pname, value in comp.parameters.items():
                _set_by_type(slaves[name], variables[name][pname], value)
        # per target component: (source slave, [source vr], [target vr])
        feeds = {name: [] for name in order}
        for c in spec.connections:
            feeds[c.target.component].append(
                (slaves[c.source.component], [variables[c.source.component][c.source.variable].valueReference],
                 [variables[c.target.component][c.target.variable].valueReference]))
        for name in order:
            slaves[name].setupExperiment(startTime=t_start, stopTime=m.stop_time)
            slaves[name].enterInitializationMode()
        for _ in range(len(order) + 1):  # propagate initial outputs along the graph
            for name in order:
                for src, svr, dvr in feeds[name]:
                    slaves[name].setReal(dvr, src.getReal(svr))
        for name in order:
            slaves[name].exitInitializationMode()
        loop = [(slaves[name], feeds[name]) for name in order]

        t0 = time.perf_counter()
        for n in range(n_steps):
            t = t_start + n * h
            for fmu, inputs in loop:
                for src, svr, dvr in inputs:
                    fmu.setReal(dvr, src.getReal(svr))
                fmu.doStep(t, h)
        seconds = time.perf_counter() - t0

        plant = variables["plant"]
        state = {f"plant.{v}": slaves["plant"].getReal([plant[v].valueReference])[0]
                 for v in (s.split(".")[1] for s in STATE)}
        return Timing("naive-fmpy", seconds, n_steps, state)
    finally:
        for slave in slaves.values():
            try:
                slave.terminate()
            finally:
                slave.freeInstance()
        shutil.rmtree(tmp, ignore_errors=True)


# -- 3. libcosim ------------------------------------------------------------------
def libcosim_version() -> str:
    from importlib.metadata import version

    from libcosimpy._internal import libcosimc

    class _V(ctypes.Structure):
        _fields_ = [("major", ctypes.c_int), ("minor", ctypes.c_int), ("patch", ctypes.c_int)]

    fn = libcosimc().cosim_libcosim_version
    fn.restype, fn.argtypes = _V, []
    v = fn()
    return f"libcosimpy {version('libcosimpy')} (libcosim {v.major}.{v.minor}.{v.patch})"


def run_libcosim(spec: SystemSpec, observe: bool = False, pin: bool = False) -> Timing:
    """libcosim's fixed-step algorithm over the same FMU files; with observe,
    a last-value observer is attached and the final state is read from it;
    with pin, the calling thread is bound to one CPU while the execution is
    built and run, so libcosim's worker threads (created with it) share that
    CPU with it (Linux only)."""
    if not pin:
        return _run_libcosim(spec, observe)
    allowed = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(allowed)})
    try:
        result = _run_libcosim(spec, observe)
    finally:
        os.sched_setaffinity(0, allowed)
    result.name += "-pinned"
    return result


def _run_libcosim(spec: SystemSpec, observe: bool) -> Timing:
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    m = spec.master
    step_ns = round(m.step * 1e9)
    stop_ns = round(m.stop_time * 1e9)
    if m.start_time != 0 or abs(step_ns - m.step * 1e9) > 1e-6 or stop_ns % step_ns:
        raise ValueError("libcosim run: start 0 and a step of whole nanoseconds dividing the stop time")
    n_steps = stop_ns // step_ns
    ex = CosimExecution.from_step_size(step_ns)
    index, variables, keep = {}, {}, []
    for name in sorted(spec.components):
        path = str(spec.components[name].fmu)
        variables[name] = {v.name: v for v in read_model_description(path).modelVariables}
        slave = CosimLocalSlave(fmu_path=path, instance_name=name)
        keep.append(slave)
        index[name] = ex.add_local_slave(slave)
        if index[name] < 0:
            raise RuntimeError(f"libcosim could not load {path}")
    for name, comp in spec.components.items():
        for pname, value in comp.parameters.items():
            var = variables[name][pname]
            if var.type in REAL_TYPES:
                ok = ex.real_initial_value(index[name], var.valueReference, float(value))
            elif var.type == "Integer":
                ok = ex.integer_initial_value(index[name], var.valueReference, int(value))
            else:
                ok = ex.boolean_initial_value(index[name], var.valueReference, bool(value))
            if not ok:
                raise RuntimeError(f"libcosim refused {name}.{pname} = {value!r}")
    for c in spec.connections:
        status = ex.connect_real_variables(index[c.source.component],
                                           variables[c.source.component][c.source.variable].valueReference,
                                           index[c.target.component],
                                           variables[c.target.component][c.target.variable].valueReference)
        if status != 0:  # this one returns libcosimc's status code, not a bool
            raise RuntimeError(f"libcosim refused the connection {c}")
    observer = None
    if observe:
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
    if not ex.step(1):  # initialisation and the first step, untimed
        raise RuntimeError("libcosim: first step failed")
    t0 = time.perf_counter()
    if not ex.simulate_until(stop_ns):
        raise RuntimeError("libcosim: simulate_until failed")
    seconds = time.perf_counter() - t0
    if ex.status().current_time != stop_ns:
        raise RuntimeError(f"libcosim stopped at {ex.status().current_time} ns, not {stop_ns}")
    state = {}
    if observer is not None:
        plant = variables["plant"]
        names = [s.split(".")[1] for s in STATE]
        values = observer.last_real_values(index["plant"], [plant[v].valueReference for v in names])
        state = {f"plant.{v}": float(x) for v, x in zip(names, values)}
    return Timing("libcosim" + ("+observer" if observe else ""), seconds, n_steps - 1, state)


def have_libcosim() -> bool:
    try:
        import libcosimpy  # noqa: F401
    except ImportError:
        return False
    return True


# -- checks -------------------------------------------------------------------------
@dataclass
class Check:
    what: str
    ok: bool
    worst: float
    tolerance: float

    def line(self) -> str:
        kind = "exact" if self.tolerance == 0 else f"|diff| <= {self.tolerance:g}"
        return f"{'PASS' if self.ok else 'FAIL'}  {self.what}: max |diff| = {self.worst:.3g} ({kind})"


def compare(a: Timing, b: Timing, tolerance: float, names=("plant.x", "plant.y")) -> Check:
    diffs = [abs(a.state[n] - b.state[n]) for n in names]
    worst = max(diffs)
    ok = all(math.isfinite(a.state[n]) and math.isfinite(b.state[n]) for n in names) and worst <= tolerance
    return Check(f"{a.name} vs {b.name} on {', '.join(names)}", ok, worst, tolerance)


def checks(results: dict[str, Timing]) -> list[Check]:
    out = [compare(results["master-gauss-seidel"], results["naive-fmpy"], 0.0, STATE)]
    for name in ("libcosim+observer", "libcosim+observer-pinned"):
        if name in results:
            out.append(compare(results["master-jacobi"], results[name], LIBCOSIM_ATOL))
    return out


# -- the whole benchmark ------------------------------------------------------------
def measure(system: Path | str = DEFAULT_SYSTEM, stop_time: float = 60.0, step: float = 1e-3, repeat: int = 3,
            libcosim: bool = True, warmup: bool = True,
            progress=None) -> tuple[dict[str, list[Timing]], dict[str, Timing]]:
    """Every loop `repeat` times, interleaved (after one short untimed pass
    of each when warmup). Returns (all timings by loop, the last result of
    each loop, with its final state, plus the libcosim run with observer)."""
    def loops(stop: float) -> list[tuple[str, object]]:
        gs = make_spec(system, stop, step, "gauss-seidel")
        jac = make_spec(system, stop, step, "jacobi")
        out = [("master-gauss-seidel", lambda: run_master(gs)), ("floor-gauss-seidel", lambda: run_floor(gs)),
               ("master-jacobi", lambda: run_master(jac)), ("floor-jacobi", lambda: run_floor(jac)),
               ("call-cost", lambda: run_call_cost(gs)),
               ("naive-fmpy", lambda: run_naive(gs))]
        if libcosim:
            out.append(("libcosim", lambda: run_libcosim(jac)))
            if hasattr(os, "sched_setaffinity"):
                out.append(("libcosim-pinned", lambda: run_libcosim(jac, pin=True)))
        return out

    if warmup:  # first calls into numpy, ctypes and the FMUs in a process run slow
        if progress:
            progress("warm-up (untimed)")
        for _, fn in loops(step * min(_steps(make_spec(system, stop_time, step)), 500)):
            fn()
    timed = loops(stop_time)
    timings: dict[str, list[Timing]] = {name: [] for name, _ in timed}
    for r in range(repeat):
        for name, fn in timed:
            if progress:
                progress(f"repeat {r + 1}/{repeat}: {name}")
            timings[name].append(fn())
    final = {name: runs[-1] for name, runs in timings.items()}
    if libcosim:
        jac = make_spec(system, stop_time, step, "jacobi")
        for pin in (False, True) if "libcosim-pinned" in timings else (False,):
            if progress:
                progress(f"libcosim with a last-value observer{', pinned' if pin else ''} (final state)")
            result = run_libcosim(jac, observe=True, pin=pin)
            final[result.name] = result
    return timings, final


def best(runs: list[Timing]) -> float:
    return min(t.us_per_step for t in runs)


def median(runs: list[Timing]) -> float:
    return statistics.median(t.us_per_step for t in runs)


def machine() -> dict[str, str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import fmpy
    import numpy
    nproc = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    info = {"machine": f"{platform.system()} {platform.machine()}, nproc {nproc}, {cpu}",
            "python": platform.python_version(), "fmpy": fmpy.__version__, "numpy": numpy.__version__}
    try:
        info["libcosim"] = libcosim_version()
    except Exception as exc:  # not installed or no version symbol
        info["libcosim"] = f"not available ({type(exc).__name__})"
    return info


def command_line(argv: list[str]) -> str:
    cmd = "python -m windquad_cosim.bench.master" + (" " + shlex.join(argv) if argv else "")
    return f"make bench  (runs: {cmd})" if os.environ.get("MAKELEVEL") and not argv else cmd


def worst(runs: list[Timing]) -> float:
    return max(t.us_per_step for t in runs)


def revision() -> str:
    """HEAD, and whether the master's own files differ from it."""
    import subprocess

    def git(*a: str) -> str:
        return subprocess.run(["git", "-C", str(REPO_ROOT), *a], capture_output=True, text=True,
                              check=True).stdout.strip()
    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--", "src/windquad_cosim").splitlines()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    changed = sorted(Path(line[3:]).name for line in dirty if line[3:].endswith(".py")
                     and "bench/" not in line[3:])
    return head + (f" with uncommitted changes to {', '.join(changed)}" if changed else "")


def report(timings: dict[str, list[Timing]], final: dict[str, Timing], args, argv: list[str]) -> str:
    info = machine()
    n = final["master-gauss-seidel"].steps
    b = {name: best(runs) for name, runs in timings.items()}
    gs, jac = b["master-gauss-seidel"], b["master-jacobi"]
    lines = [BEGIN, "## Master vs naive fmpy loop vs libcosim (`windquad_cosim.bench.master`)", "",
             "| | |", "|---|---|",
             f"| date | {_dt.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')} |",
             f"| machine | {info['machine']}; load average {args.load[0]:.2f} before, {args.load[1]:.2f} after |",
             f"| software | Python {info['python']}, fmpy {info['fmpy']}, numpy {info['numpy']}, {info['libcosim']} |",
             f"| revision | {revision()} |",
             f"| command | `{command_line(argv)}` |",
             f"| scenario | {Path(args.system).name}, the project's FMI 2.0 FMUs, {args.stop_time:g} s at a "
             f"{args.step:g} s communication step ({n} steps), controller h_c = {args.step:g} s (every component "
             "steps every step); nothing recorded |",
             f"| statistics | microseconds per communication step of the stepping loop only (no instantiation, no "
             f"initialisation); best, median and worst of {args.repeat} interleaved repeats after an untimed "
             "warm-up; ratios are best against best |",
             "", "| loop | best | median | worst | best / master GS | best / master Jacobi |",
             "|---|---:|---:|---:|---:|---:|"]

    def row(label: str, name: str) -> str:
        if name in timings:
            v, rest = b[name], f"{median(timings[name]):.2f} | {worst(timings[name]):.2f}"
        else:
            v, rest = final[name].us_per_step, "(1 run) |"
        return f"| {label} | {v:.2f} | {rest} | {v / gs:.2f} | {v / jac:.2f} |"

    lines += [row("project master, Gauss-Seidel (`Simulation.run`)", "master-gauss-seidel"),
              row("project master, Jacobi (`Simulation.run`)", "master-jacobi"),
              row("naive fmpy loop: `FMU2Slave.getReal`/`setReal` per connection, `doStep`; GS order",
                  "naive-fmpy")]
    if "libcosim" in timings:
        lines.append(row("libcosim fixed step, no observer", "libcosim"))
        if "libcosim-pinned" in timings:
            lines.append(row("libcosim fixed step, no observer, process pinned to one CPU", "libcosim-pinned"))
        lines.append(row("libcosim fixed step + last-value observer (for the state check)", "libcosim+observer"))
        if "libcosim+observer-pinned" in final:
            lines.append(row("libcosim fixed step + last-value observer, pinned to one CPU",
                             "libcosim+observer-pinned"))
    lines += ["", f"- naive fmpy / master Gauss-Seidel = **{b['naive-fmpy'] / gs:.2f}x** (target: at least 2x)"]
    if "libcosim" in timings:
        lines.append(f"- libcosim / master Jacobi = **{b['libcosim'] / jac:.2f}x** best against best, "
                     f"{median(timings['libcosim']) / median(timings['master-jacobi']):.2f}x median against "
                     "median (target: > 1; both exchange Jacobi-like)")
        if "libcosim-pinned" in timings:
            lines.append(f"- libcosim pinned to one CPU / master Jacobi = **{b['libcosim-pinned'] / jac:.2f}x**")
    fg, fj, cc = b["floor-gauss-seidel"], b["floor-jacobi"], b["call-cost"]

    def pct(x: float, of: float) -> str:
        return f"{x:.2f} ({100 * x / of:.0f} %)"

    lines += ["", "Where the master's time goes (us/step, best; the sub-rows are differences of bests, so noise "
              "of a few tenths):", "",
              "| | Gauss-Seidel | Jacobi |", "|---|---:|---:|",
              f"| master, total | {gs:.2f} | {jac:.2f} |",
              f"| inside FMU calls = floor loop (the master's 10 ctypes calls per step, nothing else) | "
              f"{pct(fg, gs)} | {pct(fj, jac)} |",
              f"| - of which the ctypes calls themselves (the same 10 calls as fmi2GetReal with nvr = 0) | "
              f"{pct(cc, gs)} | |",
              f"| - of which the FMUs' own work (floor - call cost) | {pct(fg - cc, gs)} | |",
              f"| master overhead = total - floor: moving values (numpy), status checks, divergence check, "
              f"observers, the Python loop | {pct(gs - fg, gs)} | {pct(jac - fj, jac)} |"]
    lines += ["", "Final-state checks:", ""]
    lines += [f"- {c.line()}" for c in checks(final)]
    lines += ["", "Method. Master: `Simulation(spec, record=False)`, `initialize()` untimed, then `run()` timed. "
              "Floor: a second loop on a freshly initialised Simulation that makes exactly the master's C calls "
              "(fmi2SetReal on each component's input port, fmi2DoStep, fmi2GetReal on its output port: the same "
              "C functions and argument tuples, the same order, the same time arithmetic) and "
              "nothing else; so FMU time = floor (ctypes call cost included, which no Python master avoids) and "
              "master overhead = master - floor. The floor moves no values between FMUs, so they see their "
              "initial inputs throughout; their arithmetic does not depend on the values. "
              "Naive loop: fmpy's FMU2Slave as a user writes it, "
              "same wiring, parameters and initialisation, in the master's Gauss-Seidel order, so it must match "
              "the master bit for bit. libcosim: the same FMU files, connections and start values in a "
              "fixed-step execution; its first step (which runs its initialisation) is untimed, the rest is "
              "timed with no observer; the final state is read from a separate run with a last-value observer "
              "(which reads every variable every step). libcosim steps its slaves on a worker thread pool; "
              "unpinned, its time depends on where the scheduler puts those threads (cross-CPU wake-ups), so "
              "it is also measured with the process bound to one CPU. It computes the communication points in "
              "integer nanoseconds where the master uses start + n*h, so it is compared with the Jacobi master "
              "to a tolerance.", END]
    return "\n".join(lines) + "\n"


def write_section(path: Path, section: str, begin: str = BEGIN, end: str = END) -> None:
    """Replace a benchmark's delimited section of `path` (or append it)."""
    text = path.read_text() if path.exists() else "# Benchmarks\n\nEach section is written by its own benchmark " \
                                                 "command; rerun the command to refresh it.\n"
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end) + r"\n?", re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _: section, text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)


def profile_master(spec: SystemSpec, top: int = 25) -> str:
    import cProfile
    import io
    import pstats

    with Simulation(spec, record=False) as sim:
        sim.initialize()
        prof = cProfile.Profile()
        prof.enable()
        sim.run()
        prof.disable()
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(top)
    return out.getvalue()


def micro_profile(spec: SystemSpec, number: int = 20000) -> str:
    """timeit of the pieces of one Gauss-Seidel step on an initialised
    Simulation (each piece runs `number` times; best of 5)."""
    import timeit

    with Simulation(spec, record=False) as sim:
        sim.initialize()
        fed = [item for item in sim._plan if item[3] is not None]
        slot, comp, _, values, src, set_fn, set_args, step_fn, step_args, t_arg, get_fn, get_args, _ = fed[-1]
        bus = sim.bus
        pieces = [
            ("Simulation.check_divergence() (bus.dot(bus) <= limit^2)", 1, sim.check_divergence),
            ("values[:] = bus[src] (one component's inputs)", len(fed),
             lambda: values.__setitem__(slice(None), bus[src])),
            ("one fmi2GetReal as the master calls it (arguments converted once)", 10, lambda: get_fn(*get_args)),
            ("  the same call through fmpy's argtypes", 10,
             lambda: comp._c_get(comp._handle, get_args[1], get_args[2].value, get_args[3])),
        ]
        lines = [f"{'piece':75s} {'us/call':>8s} {'calls/step':>10s} {'us/step':>8s}"]
        for label, per_step, fn in pieces:
            us = min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6
            lines.append(f"{label:75s} {us:8.3f} {per_step:10d} {us * per_step:8.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="python -m windquad_cosim.bench.master", description=__doc__.split("\n\n")[0])
    p.add_argument("--system", default=str(DEFAULT_SYSTEM), help="experiment file (default: straight_line.toml)")
    p.add_argument("--stop-time", type=float, default=60.0, help="simulated seconds (default 60)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step and controller h_c (default 0.001)")
    p.add_argument("--repeat", type=int, default=3, help="repeats per loop, best is reported (default 3)")
    p.add_argument("--out", default=str(DEFAULT_OUT),
                   help="markdown file whose bench:master section is (re)written; '-' for none")
    p.add_argument("--no-libcosim", action="store_true", help="skip libcosim")
    p.add_argument("--no-campaign", action="store_true", help="skip the campaign throughput benchmark")
    p.add_argument("--profile", action="store_true",
                   help="also print a cProfile of the Gauss-Seidel master (a separate run, not timed)")
    args = p.parse_args(argv)
    use_libcosim = not args.no_libcosim and have_libcosim()
    if not args.no_libcosim and not use_libcosim:
        print("libcosimpy is not installed: libcosim skipped", file=sys.stderr)
    load_before = os.getloadavg()[0]
    timings, final = measure(args.system, args.stop_time, args.step, args.repeat, use_libcosim,
                             progress=lambda s: print(f"  {s}", file=sys.stderr, flush=True))
    args.load = (load_before, os.getloadavg()[0])
    section = report(timings, final, args, argv)
    print(section)
    if args.profile:
        spec = make_spec(args.system, args.stop_time, args.step)
        print("cProfile of Simulation.run(), Gauss-Seidel (profiler overhead inflates every entry):")
        print(profile_master(spec))
        print("timeit of the pieces of a step (no profiler):")
        print(micro_profile(spec))
    if args.out != "-":
        write_section(Path(args.out), section)
        print(f"wrote {args.out}", file=sys.stderr)
    if not args.no_campaign:
        from . import campaign as bench_campaign

        print("campaign throughput ...", file=sys.stderr, flush=True)
        text = bench_campaign.section(bench_campaign.measure(), command_line(argv))
        print(text)
        if args.out != "-":
            write_section(Path(args.out), text, bench_campaign.BEGIN, bench_campaign.END)
    return 0 if all(c.ok for c in checks(final)) else 1


if __name__ == "__main__":
    sys.exit(main())
