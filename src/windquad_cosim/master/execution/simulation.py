"""The execution: owns time (an integer step counter times the base step),
its components and the exchanged values; the algorithm (algorithm.py: Jacobi
or Gauss-Seidel, zero-order hold or linear extrapolation, multi-rate) steps the
components and moves values; observers read, manipulators write.

Call sequence:
    sim = Simulation(spec)     # interface check; no FMU is instantiated yet
    sim.initialize()           # instantiate, set values, initialisation mode,
                               # initial outputs propagated through the graph, exit
    sim.step()                 # exactly one base communication step
    sim.get("plant.x"); sim.set("comp.input", v)
    table = sim.run()          # initialise if needed, step to the stop time,
                               # return the recorded pyarrow Table
    sim.close()                # terminate and free every FMU, also after a failure

The exchange semantics of each algorithm are in algorithm.py's docstring.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pyarrow as pa

from ...errors import ExitReason, FmuError, SystemDescriptionError
from ..fmi import crash
from ..fmi.component import DISCARD, Component, InstancePool, UnpackedFmu, fmu_tolerance, is_array
from ..fmi.types import FLOAT64_NAMES
from ..system.checks import (
    CheckReport,
    check_report,
    checked,
    grid_steps,
    set_rule_problem,
    split_element,
    type_problem,
)
from ..system.description import SystemSpec
from ..system.names import endpoint_text, split_endpoint
from ..system.optional import without_dropped
from ..system.tearing import algebraic_loops_torn
from .algorithm import Algorithm, PlanItem, Slot, algorithm_for
from .coupling import IterativeCoupling, step_problems
from .exchange import Link, PortMap, merged, snapshot, wrap_get, wrap_set
from .observers import Observer, Recorder
from .provenance import PREFIX, provenance, series_fields, with_field_metadata
from .typed_record import TypedRecorder


class Manipulator:
    """Called before every base step; may write inputs (never reads results)."""

    def before_step(self, sim: "Simulation") -> None: ...


@dataclass
class ScheduledSet(Manipulator):
    """Set an unconnected input (or tunable parameter) once the time reaches `at`."""

    at: float
    target: str
    value: float
    done: bool = False

    def before_step(self, sim: "Simulation") -> None:
        if not self.done and sim.time >= self.at - 1e-12:
            sim.set(self.target, self.value)
            self.done = True


def _memory_bytes() -> int:
    """The machine's memory (what a recording may at most take)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 1 << 62


def _check_recording_fits(spec: SystemSpec, rows: int) -> None:
    """Refuse, before the first step, a recording that cannot fit in memory."""
    need = rows * (len(spec.record) + 1) * 8
    have = _memory_bytes()
    if need > have // 2:
        raise SystemDescriptionError([
            f"recording {len(spec.record)} variables every {spec.output_interval:g} s over "
            f"{spec.master.stop_time - spec.master.start_time:g} s is {rows} rows, {need / 2**30:.3g} GiB, more than "
            f"half of this machine's {have / 2**30:.3g} GiB: raise record.interval, record fewer variables "
            "or simulate a shorter time"], spec.source)


class Simulation:
    """One co-simulation of a SystemSpec (see the module docstring)."""

    def __init__(self, spec: SystemSpec, observers: list[Observer] | None = None,
                 manipulators: list[Manipulator] | None = None, record: bool = True,
                 pool: InstancePool | None = None, report: CheckReport | None = None):
        # a campaign worker passes the check it made of this structure's first run (campaign/run_task.py)
        report = report if report is not None else check_report(spec)
        if report.problems:
            raise SystemDescriptionError(report.problems, spec.source)
        # the run's spec: its optional connections with an absent end left out (master/system/optional.py);
        # made from this spec, not taken from the report, which may be another run's of its structure
        self.spec = spec = without_dropped(spec, report.fmus)
        self.fmus: dict[str, UnpackedFmu] = report.fmus
        self.warnings: list[str] = report.warnings  # unit-less connections, algebraic loops
        self.notes: list[str] = list(spec.dropped)  # the optional connections dropped
        self.pool = pool  # reuse instances across runs (reset) instead of loading each time
        self.timings: dict[str, float] = {}  # setup_s (load or reset, values), init_s
        # capped at the largest double: NaN and inf diverge even with divergence_limit = inf
        self._limit = self.divergence_limit = min(float(spec.master.divergence_limit), float(np.finfo(np.float64).max))
        # bus.dot(bus) <= limit^2 proves every |value| <= limit, unless limit^2 overflows (then: never)
        self._limit_squared = self._limit ** 2 if self._limit < 1e150 else -1.0
        m = spec.master
        # steps the components and moves values; the execution keeps time
        self.algorithm: Algorithm = algorithm_for(m.algorithm, m.extrapolation == "linear")
        # master.coupling = iterative: the algebraic loops solved at every point (coupling.py)
        self.coupling: IterativeCoupling | None = None
        if m.coupling == "iterative":
            loops, problems = algebraic_loops_torn(spec, self.fmus)
            if m.coupling_scope == "step":
                problems += step_problems(spec, self.fmus)
            if problems:
                raise SystemDescriptionError(problems, spec.source)
            if loops or m.coupling_scope == "step":
                self.coupling = IterativeCoupling(self.algorithm, spec, self.fmus, loops)
                self.algorithm = self.coupling
                # the explicit coupling's warning (a value in the loop is the previous exchange's) no longer holds
                self.warnings = [w for w in self.warnings if not w.startswith("algebraic loop")]
                self.notes += [f"master.coupling = iterative: {lp} is solved at every communication point"
                               for lp in loops]
        self.h = float(m.step)
        self.start_time = float(m.start_time)
        self.total_steps = grid_steps(m.stop_time - m.start_time, m.step)
        self.step_index = 0
        self.exit_reason: ExitReason | None = None
        self.exit_message = ""
        self.observers: list[Observer] = list(observers or [])
        self.manipulators: list[Manipulator] = list(manipulators or [])
        self.recorder: Recorder | None = None
        self.recorded = [e for e in spec.record
                         if split_element(e.variable, self.fmus[e.component].variables)[0]
                         in self.fmus[e.component].variables]
        self.typed_recorder: TypedRecorder | None = None
        self._final_time: float | None = None  # the FMU's own time when it ended the run within a step
        if record and spec.record:
            # every recorded name is a column, NaN where an optional one is absent: the runs of a
            # campaign that swaps FMUs share one schema, so their dataset loses no column.
            # Float64 scalars go to the Recorder; other types and arrays to the TypedRecorder
            every = grid_steps(spec.output_interval, self.h)
            typed = [e for e in self.recorded if not self._fast(e.component, e.variable)]
            _check_recording_fits(spec, self.total_steps // every + 1)
            self.recorder = Recorder([str(e) for e in spec.record if e not in typed], every,
                                     self.total_steps // every + 1)
            self.observers.append(self.recorder)
            if typed:
                self.typed_recorder = TypedRecorder(typed, every)
                self.observers.append(self.typed_recorder)
        variability = {(c, v.name): v.variability for c, f in self.fmus.items() for v in f.md.modelVariables}
        self.order = self.algorithm.order(spec, variability)
        self._variability = variability
        self.components: dict[str, Component] = {}
        self._slots: list[Slot] = []
        self._plan: list[PlanItem] = []
        self._bus_index: dict[str, int] = {}
        self._out_ports: dict[str, PortMap] = {}
        self._in_ports: dict[str, PortMap] = {}
        self._links: dict[str, list[Link]] = {}
        self.bus = np.zeros(0)
        self._started = False
        self.loop = ""         # the stepping loop run() used: "native" or "python"
        self.loop_reason = ""  # why the Python loop ran when the native one was not asked against

    # -- set-up -----------------------------------------------------------------
    @property
    def time(self) -> float:
        """The communication point reached; after an FMU ended the run within a
        step, the FMU's own time (its lastSuccessfulTime)."""
        if self._final_time is not None:
            return self._final_time
        return self.start_time + self.step_index * self.h

    def _fast(self, comp: str, variable: str) -> bool:
        """Whether comp.variable is a Float64 scalar: a value of the bus (the hot path)."""
        var = self.fmus[comp].variables.get(variable)
        return var is not None and var.type in FLOAT64_NAMES and not is_array(var)

    def _instantiate(self) -> None:
        spec = self.spec
        # a transformed connection (SSP's LinearTransformation, mappings) is a typed link: it
        # transforms the value on its way, which the bus's copy (and the native kernel) do not
        fast = [c for c in spec.connections if c.transform is None
                and self._fast(c.source.component, c.source.variable)
                and self._fast(c.target.component, c.target.variable)]
        typed = [c for c in spec.connections if c not in fast]
        exported: dict[str, list[str]] = {n: [] for n in self.order}
        for c in fast:
            if c.source.variable not in exported[c.source.component]:
                exported[c.source.component].append(c.source.variable)
        for e in self.recorded:
            var = self.fmus[e.component].variables.get(e.variable)
            if var is not None and var.causality == "output" and self._fast(e.component, e.variable) \
                    and e.variable not in exported[e.component]:
                exported[e.component].append(e.variable)
        size = sum(len(v) for v in exported.values())
        self.bus = np.zeros(size)
        offset = 0
        for name in self.order:
            crash.mark(f"component '{name}': loading and instantiating its FMU")
            comp = self.pool.take(name, self.fmus[name]) if self.pool else Component(name, self.fmus[name])
            self.components[name] = comp
            self.warnings.extend(n for n in comp.notes if n not in self.warnings)
            values = spec.components[name].parameters
            if values:  # first: structural parameters size the arrays the ports are made for
                comp.set(values)
            slot = Slot(comp, spec.components[name].step_multiple)
            names = exported[name]
            slot.start, slot.stop = offset, offset + len(names)
            slot.outputs = comp.port(names, self.bus[slot.start:slot.stop])
            slot.output_names = list(names)
            for i, var in enumerate(names):
                self._bus_index[endpoint_text(name, var)] = offset + i
            offset += len(names)
            slot.index = len(self._slots)
            self._slots.append(slot)
        # every other exchanged value: typed ports and links between them (exchange.py)
        out_names: dict[str, list[str]] = {n: [] for n in self.order}
        in_names: dict[str, list[str]] = {n: [] for n in self.order}
        for c in typed:
            for ends, names in ((c.source, out_names), (c.target, in_names)):
                base = split_element(ends.variable, self.fmus[ends.component].variables)[0]
                if base not in names[ends.component]:
                    names[ends.component].append(base)
        self._out_ports = {n: PortMap.build(self.components[n], v) for n, v in out_names.items()}
        self._in_ports = {n: PortMap.build(self.components[n], v) for n, v in in_names.items()}
        for n, pm in self._in_ports.items():
            for var, (port, off, count) in pm.where.items():  # unconnected elements keep their start values
                port.values[off:off + count] = self.components[n].start_values(var)
        links: dict[str, list[Link]] = {n: [] for n in self.order}
        for c in typed:
            sv, si = split_element(c.source.variable, self.fmus[c.source.component].variables)
            dv, di = split_element(c.target.variable, self.fmus[c.target.component].variables)
            src_port, src_idx = self._out_ports[c.source.component].elements(sv, si)
            dst_port, dst_idx = self._in_ports[c.target.component].elements(dv, di)
            links[c.target.component].append(Link(src_port, src_idx, dst_port, dst_idx,
                                                  _as_values(c.transform, self.components, c)))
        self._links = {n: merged(v) for n, v in links.items()}
        slot_of = {s.component.name: i for i, s in enumerate(self._slots)}
        for slot in self._slots:
            name = slot.component.name
            feeds = [c for c in fast if c.target.component == name]
            slot.input_names = [c.target.variable for c in feeds]
            slot.inputs = slot.component.port(slot.input_names)
            slot.src = np.array([self._bus_index[str(c.source)] for c in feeds], dtype=np.intp)
            slot.src_slot = np.array([slot_of[c.source.component] for c in feeds], dtype=np.intp)
            slot.hold = np.array([self._variability[(c.source.component, c.source.variable)] != "continuous"
                                  for c in feeds], dtype=bool)
        self._build_plan()
        self.algorithm.setup(self._plan, self.bus, self.start_time,
                             lambda: snapshot([p for pm in self._out_ports.values() for p in pm.ports]))

    def initialize(self) -> None:
        """Instantiate every FMU, apply values, run initialisation mode with the
        initial outputs propagated through the connection graph, and exit it."""
        if self._started:
            raise RuntimeError("Simulation.initialize() called twice")
        self._started = True
        try:
            t0 = _time.perf_counter()
            self._instantiate()
            t1 = _time.perf_counter()
            self.timings["setup_s"] = t1 - t0
            stop = self.spec.master.stop_time
            for name, comp in self.components.items():
                comp.enter_initialization(self.start_time, stop,
                                          fmu_tolerance(comp.fmu, self.spec.components[name].relative_tolerance))
            try:
                converged = self.algorithm.initialize(self.start_time)  # initial outputs along the graph
            except FmuError as exc:
                with np.errstate(over="ignore"):
                    self._refused(exc, self.start_time)
                return
            if not converged and self.coupling is not None:
                self._end(ExitReason.NOT_CONVERGED, self.coupling.failure)
                self.timings["init_s"] = _time.perf_counter() - t1
                return
            loops = [w for w in self.warnings if w.startswith("algebraic loop")]
            if not converged and loops:
                raise SystemDescriptionError(["the initialisation exchange did not converge (the initial "
                                              "outputs still change after every component was passed its "
                                              "inputs once more than there are components): " + w
                                              for w in loops], self.spec.source)
            stop_now = [c.name for c in self.components.values() if c.exit_initialization()]
            self.algorithm.start()
            with np.errstate(over="ignore"):  # huge values overflow the check's dot product
                if not self.check_divergence():
                    return
            for obs in self.observers:
                obs.initialized(self)
            if stop_now:
                self._end(ExitReason.TERMINATED, f"{stop_now[0]} asked to terminate the simulation when "
                          f"leaving initialisation (fmi3UpdateDiscreteStates) at t={self.start_time:.6g} s")
            self.timings["init_s"] = _time.perf_counter() - t1
        except BaseException:
            self.close()
            raise

    # -- the plan and the step ---------------------------------------------------
    def _build_plan(self) -> None:
        """What a step needs of each component, resolved once: the FMI calls
        come from the component layer's hot-call API with their arguments already in C."""
        self._plan = []
        for slot in self._slots:
            comp, ins, outs = slot.component, slot.inputs, slot.outputs
            name = comp.name
            comp.step_size.value = slot.multiple * self.h  # a component's step never changes
            set_fn, get_fn = ins.set_call.function, outs.get_call.function if outs.n else None
            in_ports, out_ports = self._in_ports[name].ports, self._out_ports[name].ports
            if in_ports:  # values other than Float64 scalars: wrapped calls (exchange.py)
                set_fn = wrap_set(set_fn, ins.n, self._links[name], in_ports)
            if out_ports:
                get_fn = wrap_get(get_fn, out_ports)
            step_fn = comp.step_call.function
            if comp.event_mode:
                step_fn = _with_events(comp, step_fn)
            if crash.active is not None:  # locating a crash: say which call is under way
                set_fn, step_fn, get_fn = (None if f is None else crash.traced(
                    f, lambda c=comp, what=what: f"component '{c.name}': {what} at t={c.step_time.value:.6g} s")
                    for f, what in ((set_fn, "setting inputs"), (step_fn, "doStep"), (get_fn, "getting outputs")))
            self._plan.append(PlanItem(
                slot, comp, slot.multiple * self.h, ins.values if ins.n or in_ports else None, slot.src,
                set_fn, ins.set_call.args, step_fn, comp.step_call.args,
                comp.step_time, get_fn, outs.get_call.args, comp.terminate_requested))

    @property
    def plan(self) -> tuple[PlanItem, ...]:
        """One PlanItem per component in the algorithm's order (empty before initialize())."""
        return tuple(self._plan)

    def step(self) -> bool:
        """Exactly one base communication step. Returns False once the run has
        ended (stop time reached, discard, divergence)."""
        if not self._started:
            self.initialize()
        if self.exit_reason is not None:
            return False
        n = self.step_index
        t = self.start_time + n * self.h
        for man in self.manipulators:
            man.before_step(self)
        try:
            end = self.algorithm.do_step(n, t)
        except FmuError as exc:
            self._refused(exc, t + self.h)
            return False
        return self._finish_step(n, end)

    def _finish_step(self, n: int, end) -> bool:
        """Base step n has been taken (or ended the run: `end`): the step
        counter, the divergence check, the observers, the stop time."""
        if end is not None:
            if end.completed:
                self.step_index = n + 1
            self._end(end.reason, end.message)
            if end.reason is ExitReason.TERMINATED:
                self._record_final(end)
            return False
        self.step_index = n + 1
        if not self.check_divergence():
            return False
        for obs in self.observers:
            obs.stepped(self)
        if self.total_steps is not None and self.step_index >= self.total_steps:
            self._end(ExitReason.COMPLETED, "")
            return False
        return True

    def _record_final(self, end) -> None:
        """An FMU ended the run: its final state is recorded, at the step's end
        when it completed the step, else at the FMU's own lastSuccessfulTime."""
        if not end.completed and end.time is not None:
            self._final_time = end.time
        with np.errstate(over="ignore"):
            if not self.check_divergence():
                return
        on_row = end.completed and (self.recorder is None or self.step_index % self.recorder.every == 0)
        for obs in self.observers:
            if end.completed:
                obs.stepped(self)  # a recorder keeps the row when it is on the output interval
            if not on_row:
                obs.finished(self)  # else the final state is a row of its own

    def _refused(self, exc: FmuError, at: float) -> None:
        """An FMU call failed. Values are passed on before the divergence check
        (Gauss-Seidel, initialisation): a component refusing a NaN/inf input it
        was given means the run diverged (named by the value); otherwise it is
        the component's error, raised."""
        if not self.check_divergence(at=at):
            self.exit_message += "; then " + " ".join(line.strip() for line in str(exc).splitlines())
            return
        self._end(ExitReason.ERROR, str(exc))
        raise exc

    def check_divergence(self, at: float | None = None) -> bool:
        """Whether every exchanged value is finite and within the divergence
        limit; if not, the run ends DIVERGED at time `at` (default: now).
        The execution checks after every step."""
        limit = self._limit
        bus = self.bus
        # one dot product clears the common case (False for NaN; inf or a large value
        # fails it); only when it fails is each value looked at
        if self._limit_squared > 0 and bus.dot(bus) <= self._limit_squared:
            return True
        if not bus.size or (bus.max() <= limit and bus.min() >= -limit):
            return True
        i = int(np.argmax(~(np.abs(self.bus) <= limit)))
        name = next(k for k, v in self._bus_index.items() if v == i)
        value = self.bus[i]
        what = f"{name} = {value}" if not np.isfinite(value) else f"|{name}| = {abs(value):.6g} > {limit:g}"
        # the status says diverged; the message says what and when
        self._end(ExitReason.DIVERGED, f"{what} at t={self.time if at is None else at:.6g} s")
        return False

    def _end(self, reason: ExitReason, message: str) -> None:
        if self.exit_reason is None:
            self.exit_reason, self.exit_message = reason, message

    # -- values -------------------------------------------------------------------
    def _split(self, name: str) -> tuple[Component, str]:
        comp, var = split_endpoint(name) or (name, "")
        if not self.components:
            raise SystemDescriptionError([f"{name}: the FMUs are not instantiated; call initialize() first"])
        if comp not in self.components:
            raise SystemDescriptionError([f"no component '{comp}' in {', '.join(self.components)}"])
        if var not in self.components[comp].variables:
            raise SystemDescriptionError([f"component '{comp}' has no variable '{var}'"])
        return self.components[comp], var

    def get(self, name: str) -> Any:
        """Current value of comp.var (exchanged outputs come from the master's
        copy); an array is a list, 'comp.u[2]' one element of it."""
        if name in self._bus_index:
            return float(self.bus[self._bus_index[name]])
        comp_name, var = split_endpoint(name) or (name, "")
        fmu = self.fmus.get(comp_name)
        base, index = split_element(var, fmu.variables if fmu is not None else None)
        comp, base = self._split(endpoint_text(comp_name, base))
        value = comp.get(base)
        return value[index] if index is not None else value

    def set(self, name: str, value: Any) -> None:
        """Before initialize(): any parameter or input value. After: an
        unconnected input (connections overwrite connected ones every step)."""
        comp_name, var = split_endpoint(name) or (name, "")
        if not self._started:
            if comp_name not in self.spec.components:
                raise SystemDescriptionError([f"no component '{comp_name}'"])
            values = self.spec.components[comp_name].parameters
            before = dict(values)
            values[var] = value
            try:
                checked(self.spec)
            except SystemDescriptionError:
                values.clear()
                values.update(before)  # refused: the spec stays as it was
                raise
            return
        comp, var = self._split(name)
        v = comp.variables[var]
        rule = set_rule_problem(name, v, "step")
        if rule:
            raise SystemDescriptionError([rule])
        if any(str(c.target) == name or c.target.component == comp.name
               and split_element(c.target.variable, comp.variables)[0] == var
               for c in self.spec.connections):
            raise SystemDescriptionError([f"{name} is driven by a connection; it cannot be set directly"])
        # a wrong type or a value outside the type's range is the caller's; a bad value the FMU refuses itself
        problem = type_problem(name, v, value, comp.version, comp.structural)
        if problem:
            raise SystemDescriptionError([problem])
        comp.time = self.time
        comp.set({var: value})

    def value_reader(self, component: str, variable: str) -> Callable[[], list]:
        """A function returning every element of comp.variable as Python values:
        from the master's copy when it is exchanged, else from the FMU."""
        pm = self._out_ports.get(component)
        if pm is not None and variable in pm.where:
            port, offset, n = pm.where[variable]
            if isinstance(port.values, np.ndarray):
                return lambda: port.values[offset:offset + n].tolist()
            return lambda: list(port.values[offset:offset + n])
        comp = self.components[component]
        return lambda: (lambda v: v if isinstance(v, list) else [v])(comp.get(variable))

    def reader(self, names: list[str]) -> Callable[[np.ndarray], None]:
        """A function that copies the current values of names into an array."""
        idx = [self._bus_index.get(n) for n in names]
        absent = {str(e) for e in self.spec.record if e not in self.recorded}
        if all(i is not None or n in absent for n, i in zip(names, idx)):  # the usual case: no FMU call
            pos = np.array([k for k, i in enumerate(idx) if i is not None], dtype=np.intp)
            where = np.array([i for i in idx if i is not None], dtype=np.intp)
            bus = self.bus
            if len(pos) == len(names):
                return lambda out: np.take(bus, where, out=out)

            def read_some(out: np.ndarray) -> None:
                out.fill(math.nan)
                out[pos] = bus[where]
            return read_some
        getters = [(lambda i=i: self.bus[i]) if i is not None else
                   (lambda: math.nan) if n in absent else (lambda n=n: float(self.get(n)))
                   for n, i in zip(names, idx)]

        def read(out: np.ndarray) -> None:
            for k, g in enumerate(getters):
                out[k] = g()
        return read

    # -- whole runs ---------------------------------------------------------------
    def run(self, stop_time: float | None = None, progress: Callable[[int, int], None] | None = None) -> pa.Table:
        """Step to stop_time (default: master.stop_time) and return the recording."""
        self.advance(stop_time, progress)
        return self.table()

    def advance(self, stop_time: float | None = None, progress: Callable[[int, int], None] | None = None) -> None:
        """Step to stop_time (default: master.stop_time), in the native kernel
        when master.kernel allows and it can run the plan (`loop` says which ran)."""
        if not self._started:
            self.initialize()
        planned = grid_steps(self.spec.master.stop_time - self.start_time, self.h)
        target = planned if stop_time is None else grid_steps(stop_time - self.start_time, self.h)
        problems = []
        if target is None:
            problems.append(f"stop time {stop_time} is not on the grid of master.step {self.h}")
        elif target > planned:
            problems.append(f"stop time {stop_time} is past master.stop_time {self.spec.master.stop_time}, "
                            "the stop time the FMUs were initialised with")
        else:
            problems += [f"stop time {stop_time}: component '{s.component.name}' steps every {s.multiple} "
                         "base steps and would step past it" for s in self._slots if target % s.multiple]
        if problems:
            raise SystemDescriptionError(problems, self.spec.source)
        if self.exit_reason is ExitReason.COMPLETED and target > self.step_index:
            self.exit_reason = None  # an earlier run(stop_time) ended sooner: go on from there
        self.total_steps = max(target, self.step_index)
        native = self._native_loop()
        # a diverging run overflows the check's dot product, and inf - inf in linear extrapolation
        # is NaN: the divergence check reports both, numpy need not warn
        with np.errstate(over="ignore", invalid="ignore"):
            if native is not None:
                self._run_native(native, progress)
            while self.exit_reason is None and self.step_index < self.total_steps:
                if not self.step():
                    break
                if progress is not None and self.step_index % 1000 == 0:
                    progress(self.step_index, self.total_steps)
        if progress is not None:
            progress(self.step_index, self.total_steps)
        if self.exit_reason is None:
            self._end(ExitReason.COMPLETED, "")

    def _native_loop(self):
        """The native kernel for this run (master/kernel), or None: the Python
        loop, with the reason in loop_reason (master.kernel = "native" raises it)."""
        from .. import kernel
        wanted = self.spec.master.kernel
        self.loop, self.loop_reason = "python", ""
        if wanted == "python":
            self.loop_reason = "master.kernel = python"
            return None
        try:
            reason = ("master.coupling = iterative: the algebraic loop (or, with master.coupling_scope = step, the "
                      "step) is iterated in Python") if self.coupling is not None else kernel.why_not(self)
            native = None if reason else kernel.NativeLoop(self)
        except kernel.KernelUnavailable as exc:
            reason = str(exc)
        if reason:
            if wanted == "native":
                raise SystemDescriptionError([f"master.kernel = native: the native kernel cannot run this "
                                              f"system: {reason}"], self.spec.source)
            self.loop_reason = reason
            return None
        self.loop = "native"
        return native

    def _run_native(self, native, progress) -> None:
        """Steps in the kernel, many per call: up to the stop time, the Recorder's
        room or the next progress report. Whatever it returns for is handled
        by the same code as the Python loop's (kernel.c: what it has done then)."""
        from .. import kernel
        h, every = self.h, self.recorder.every if self.recorder is not None else 0
        while self.exit_reason is None and self.step_index < self.total_steps:
            n0 = self.step_index
            n1 = self.total_steps
            if every:
                n1 = min(n1, (n0 // every + native.room()) * every)
            if progress is not None:
                n1 = min(n1, (n0 // 1000 + 1) * 1000)
            r = native.run(n0, n1)
            if r.code == kernel.DONE:
                self.step_index = n1
                if self.step_index >= self.total_steps:
                    self._end(ExitReason.COMPLETED, "")
            else:
                self.step_index = n = r.step  # steps before n are complete, recorded and checked
                t = self.start_time + n * h
                item = self._plan[r.item] if r.item >= 0 else None
                if r.code == kernel.DIVERGE:
                    self._finish_step(n, None)  # step n is complete: the Python check decides
                elif r.code == kernel.ERROR:
                    call = {"set": item.slot.inputs.set_call, "step": item.component.step_call,
                            "get": item.slot.outputs.get_call}[r.call]
                    try:
                        item.component.check(r.status, call.name)
                    except FmuError as exc:
                        self._refused(exc, t + h)
                        return
                elif r.code == kernel.DISCARD:
                    self._finish_step(n, self.algorithm.discarded(tuple(item), t))
                else:  # kernel.TERMINATE
                    comp = item.component
                    self._finish_step(n, self.algorithm.terminated(comp, t, item.span, comp.last_successful_time,
                                                                    "fmi3DoStep terminateSimulation"))
            if progress is not None and self.exit_reason is None and self.step_index % 1000 == 0:
                progress(self.step_index, self.total_steps)

    def recorder_positions(self) -> np.ndarray | None:
        """The bus index of each of the Recorder's columns (-1: an optional
        variable its FMU does not have, recorded as NaN), or None when one is
        read from its FMU (sim.reader's slow path)."""
        absent = {str(e) for e in self.spec.record if e not in self.recorded}
        idx = [self._bus_index.get(n) for n in self.recorder.names]
        if not all(i is not None or n in absent for n, i in zip(self.recorder.names, idx)):
            return None
        return np.array([-1 if i is None else i for i in idx], dtype=np.int64)

    def table(self) -> pa.Table:
        """The recording: time (on the decimal grid), step and the recorded
        variables, with units and descriptions as field metadata and the run's
        provenance (system, values, FMUs, master, versions) as schema metadata
        (master/execution/provenance.py)."""
        meta = {"status": (self.exit_reason or ExitReason.COMPLETED).value, "message": self.exit_message,
                "system": self.spec.name, "step": repr(self.h), "algorithm": self.spec.master.algorithm,
                "extrapolation": self.spec.master.extrapolation, **provenance(self.spec, self.fmus)}
        if self.coupling is not None:  # only then: the metadata of a run without iteration is as before
            meta[PREFIX + "coupling"] = self.coupling.stats.metadata()
        if self.recorder is None:
            table = pa.table({"time": pa.array([], pa.float64()), "step": pa.array([], pa.int64())}, metadata=meta)
            return with_field_metadata(table, series_fields(self.spec, self.fmus, []))
        table = self.recorder.table(meta)
        if self.typed_recorder is not None:
            for column, array in self.typed_recorder.columns():
                table = table.append_column(column, array)
            first = [c for c in table.column_names if c not in self._record_columns()]
            table = table.select(first + [c for c in self._record_columns() if c in table.column_names])
        names = [c for c in table.column_names if c not in ("time", "step")]
        return with_field_metadata(table, series_fields(self.spec, self.fmus, names))

    def _record_columns(self) -> list[str]:
        """The recorded columns in record.variables order (an array: one column per element)."""
        out = []
        for e in self.spec.record:
            if self.typed_recorder is not None and e in self.typed_recorder.endpoints:
                out += self.typed_recorder.names_of(e)
            else:
                out.append(str(e))
        return out

    def close(self) -> None:
        """Terminate and free every FMU (or, with a pool, reset it for the next
        run); safe to call more than once. A failed FMU is not terminated (FMI
        allows no terminate after an error)."""
        if self.pool is not None:
            for comp in self.components.values():
                self.pool.give(comp)
            self.components.clear()
            return
        for comp in self.components.values():
            try:
                comp.terminate()
            except FmuError:
                pass  # the run has already failed or is ending; freeing matters more
            finally:
                comp.free()
        self.components.clear()

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _as_values(transform, components: dict[str, Component], conn):
    """A connection's transformation with an enumeration mapping's item names made the
    integers the FMUs exchange (the source's items for its sources, the target's for its targets)."""
    if transform is None or transform.kind != "enum":
        return transform
    import dataclasses

    def items(end):
        var = components[end.component].variables[end.variable]
        declared = getattr(var, "declaredType", None)
        return {i.name: int(i.value) for i in getattr(declared, "items", None) or ()}
    src, dst = items(conn.source), items(conn.target)
    return dataclasses.replace(transform, kind="map", table=tuple((src[s], dst[t]) for s, t in transform.table
                                                                  if s in src and t in dst))


def _with_events(comp: Component, step_fn):
    """fmi3DoStep of an FMU in event mode: an event it signals
    (eventHandlingNeeded) is handled before its outputs are read."""
    flags = comp.step_flags

    def step_and_events(*args) -> int:
        status = step_fn(*args)
        if status <= DISCARD and flags[0].value and not flags[1].value and comp.handle_event():
            flags[1].value = True  # terminateSimulation from the event update
        return status
    return step_and_events
