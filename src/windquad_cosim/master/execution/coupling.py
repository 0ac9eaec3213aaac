"""Iterative coupling (master.coupling = "iterative"): algebraic loops solved at initialisation
and at every communication point (docs/algebraic-loops.md).

An algebraic loop is a cycle of connections closed through direct feedthrough (an output that
depends on an input at the same instant). With the default, explicit coupling one value in the
loop is always the previous exchange's. Here the loop's tear inputs (master/system/tearing.py)
are the unknowns u of r(u) = g(u) - u = 0, where g(u) is what the tears' sources output once
the loop's components were given u (and each other's outputs) in order: the master sets inputs
and reads outputs, which FMI 2.0 and 3.0 co-simulation allow at a communication point (outputs
with direct feedthrough reflect the inputs set). No FMU state changes, so no step is redone.

IterativeCoupling wraps the execution's algorithm (Jacobi or Gauss-Seidel): each step is the
algorithm's, then the loop is solved at the point reached; components outside the loops that
depend on a loop's outputs directly are given the solved values once more. Methods:

- fixed-point: u <- u + w (g(u) - u), w = master.coupling_relaxation (Gauss-Seidel through the
  loop: each component sees the outputs the ones before it just gave). Converges when the loop
  gain is below 1 (with w < 1, also some above).
- newton: quasi-Newton, with a Jacobian of r by finite differences (one evaluation per tear),
  kept from point to point with Broyden's updates and made anew when a step with a kept one does
  not halve the residual; a linear loop converges in one iteration at every point.

Converged when every |r_i| <= master.coupling_tolerance * (1 + |u_i|). Not converged after
master.coupling_max_iterations (or a residual that is not finite): the run ends not_converged,
its message naming the loop, the time, the point and the residual."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import ExitReason
from ..fmi.capabilities import capability
from ..fmi.component import DISCARD, is_array
from ..fmi.types import FLOAT64_NAMES
from ..system.description import MasterSettings, SystemSpec
from ..system.ordering import topological, variable_graph
from ..system.tearing import Loop
from .algorithm import PlanItem, StepEnd

SLOW_ITERATIONS = 20  # a point that needs more is reported as converging slowly
FD_STEP = math.sqrt(np.finfo(float).eps)


@dataclass
class CouplingStats:
    """What the iteration did over the run (the campaign row's coupling_ columns)."""

    points: int = 0            # communication points solved (initialisation included)
    iterations: int = 0        # updates of the tear values, over the run
    max_iterations: int = 0    # the most one point needed
    max_at: float = math.nan   # where
    evaluations: int = 0       # passes through the loop (set inputs, read outputs)
    residual: float = 0.0      # the scaled residual max |r_i| / (1 + |u_i|) at the last point
    max_residual: float = 0.0  # the largest final one over the run
    loops: list[str] = field(default_factory=list)
    # master.coupling_scope = step
    steps: int = 0                # steps iterated
    step_iterations: int = 0      # their iterations, over the run
    max_step_iterations: int = 0
    redone: int = 0               # steps redone from saved FMU states

    def columns(self) -> dict[str, Any]:
        return {"coupling_iterations": self.iterations, "coupling_iterations_max": self.max_iterations,
                "coupling_residual": self.max_residual, "coupling_redone": self.redone}

    @property
    def slow(self) -> str:
        """The note a slowly converging loop gets ("" when it did not)."""
        if self.max_iterations < SLOW_ITERATIONS:
            return ""
        return (f"the algebraic loop converged slowly: {self.max_iterations} iterations at t={self.max_at:.6g} s "
                f"({self.iterations / max(self.points, 1):.3g} per communication point on average); "
                "master.coupling_method = \"newton\" (or a coupling_relaxation below 1 for a loop that "
                "oscillates) converges in fewer")

    def metadata(self) -> str:
        return json.dumps({"points": self.points, "iterations": self.iterations,
                           "max_iterations": self.max_iterations, "evaluations": self.evaluations,
                           "residual": self.residual, "max_residual": self.max_residual, "loops": self.loops,
                           "steps": self.steps, "step_iterations": self.step_iterations,
                           "max_step_iterations": self.max_step_iterations, "redone": self.redone})


class _Ended(Exception):
    """A step ended the run while it was being redone (discard, terminate, a loop not converged)."""

    def __init__(self, end: StepEnd):
        super().__init__(end.message)
        self.end = end


def can_save_state(fmu) -> bool:
    """Whether the FMU can get and set its state (canGetAndSetFMUstate / canGetAndSetFMUState):
    what a step redone here and the adaptive step's rollback need."""
    return capability(fmu, "canGetAndSetFMUstate") or capability(fmu, "canGetAndSetFMUState")


def step_problems(spec: SystemSpec, fmus: dict) -> list[str]:
    """Why master.coupling_scope = step cannot redo this system's steps (empty: it can)."""
    out = [f"component '{n}': step_multiple {c.step_multiple}: master.coupling_scope = step redoes every "
           "component's step together, it needs 1" for n, c in spec.components.items() if c.step_multiple != 1]
    out += [f"component '{n}': its FMU cannot get and set its state (canGetAndSetFMUstate): master.coupling_scope "
            "= step cannot redo a step (master.coupling_scope = point needs no rollback)"
            for n, f in fmus.items() if not can_save_state(f)]
    for c in spec.connections:  # other values are not held over a redone step: refused, not mixed
        fmu = fmus.get(c.source.component)
        var = fmu.variables.get(c.source.variable.split("[")[0]) if fmu is not None else None
        if var is not None and (var.type not in FLOAT64_NAMES or is_array(var)):
            out.append(f"connection '{c}': master.coupling_scope = step redoes steps with Float64 scalars exchanged, "
                       f"and {c.source} is {'an array of' if is_array(var) else 'of type'} {var.type}")
    if spec.master.step_control != "fixed":
        out.append("master.coupling_scope = step needs master.step_control = fixed (the adaptive step rolls back "
                   "on its own)")
    return out


class IterativeCoupling:
    """An Algorithm (algorithm.py's protocol) around another: its steps, then the loops solved."""

    def __init__(self, base, spec: SystemSpec, fmus: dict, loops: list[Loop]):
        self.base = base
        self.name = base.name
        self.loops = loops
        m: MasterSettings = spec.master
        self.method = m.coupling_method
        self.tolerance = float(m.coupling_tolerance)
        self.max_iterations = int(m.coupling_max_iterations)
        self.relaxation = float(m.coupling_relaxation)
        # tear values beyond it are not tried: the iteration has diverged (an FMU may refuse them)
        self.limit = min(float(m.divergence_limit), float(np.finfo(np.float64).max))
        self.stats = CouplingStats(loops=[str(lp) for lp in loops])
        self.failure = ""
        self._spec, self._fmus = spec, fmus
        self._jacobians: dict[str, np.ndarray | None] = {}  # newton's, kept from point to point (and step to step)
        self.scope = m.coupling_scope

    def __getattr__(self, name: str):  # what the execution reads of its algorithm (_discarded, linear, ...)
        return getattr(self.base, name)

    def order(self, spec: SystemSpec, variability: dict[tuple[str, str], str]) -> list[str]:
        return self.base.order(spec, variability)

    # -- set-up ------------------------------------------------------------------
    def setup(self, plan: list[PlanItem], bus: np.ndarray, start_time: float, extra_state=None) -> None:
        self.base.setup(plan, bus, start_time, extra_state)
        self.plan, self.bus = list(plan), bus
        by_name = {item.component.name: item for item in plan}
        tears = [t for lp in self.loops for t in lp.tears]
        self.tear_names = tears
        self.tear_loop = [i for i, lp in enumerate(self.loops) for _ in lp.tears]
        where: dict[str, list[tuple[int, int]]] = {}
        src = []
        for k, name in enumerate(tears):
            comp, _, var = name.partition(".")
            slot = by_name[comp].slot
            pos = slot.input_names.index(var)
            where.setdefault(comp, []).append((pos, k))
            src.append(int(slot.src[pos]))
        self.src = np.array(src, dtype=np.intp)
        edges = variable_graph(self._spec, self._fmus)
        on_loop = {v for lp in self.loops for v in lp.variables}
        torn = set(tears)
        # the loop's components in the order of the cut graph; passes: 1 when it is acyclic
        names = sorted({c for lp in self.loops for c in lp.components})
        preds: dict[str, set[str]] = {n: set() for n in names}
        for c in self._spec.connections:
            dst = f"{c.target.component}.{c.target.variable}"
            if c.target.component in preds and dst in on_loop and dst not in torn \
                    and c.source.component in preds and c.source.component != c.target.component:
                preds[c.target.component].add(c.source.component)
        order = topological(names, preds)
        acyclic = all(not (preds[n] & set(order[i:])) for i, n in enumerate(order))
        self.passes = 1 if acyclic else sum(1 for v in on_loop if v not in torn) + 1
        self.sweep = [(by_name[n], where.get(n, [])) for n in order]
        # outside the loops: the components whose outputs depend directly on a loop's, once after
        reach, todo = set(), [v for v in on_loop]
        while todo:
            for nxt in edges.get(todo.pop(), ()):
                if nxt not in reach and nxt not in on_loop:
                    reach.add(nxt)
                    todo.append(nxt)
        after = {v.partition(".")[0] for v in reach} - set(names)
        after_edges = {n: {c.source.component for c in self._spec.connections
                           if c.target.component == n and c.source.component in after} - {n} for n in after}
        self.after = [by_name[n] for n in topological(sorted(after), after_edges) if by_name[n].inputs is not None]
        # master.coupling_scope = step: the unknowns are the continuous outputs inputs are given
        # (a discrete-time one holds its value at t over the step, as it always does)
        held = {int(i) for item in plan for i, h in zip(item.sources, item.slot.hold) if h}
        self.step_free = np.array(sorted({int(i) for item in plan for i in item.sources} - held), dtype=np.intp)
        names = {i: f"{item.component.name}.{v}" for item in plan if item.slot.outputs is not None
                 for i, v in zip(range(item.slot.start, item.slot.stop), item.slot.output_names)}
        self.free_names = [names.get(int(i), f"bus[{int(i)}]") for i in self.step_free]

    # -- the calls of the execution ------------------------------------------------
    def initialize(self, start_time: float) -> bool:
        self.base.initialize(start_time)  # the initial outputs along the graph, then the loop solved
        return self._solve(start_time, "initialisation") is None

    def start(self) -> None:
        self.base.start()

    def do_step(self, n: int, t: float) -> StepEnd | None:
        if self.scope == "step":
            return self._implicit_step(n, t)
        end = self.base.do_step(n, t)
        if end is not None:
            return end
        t_end = t + min(item.component.step_size.value / item.slot.multiple for item in self.plan)
        return self._solve(t_end, f"communication point {n + 1}")

    # -- master.coupling_scope = step: the step redone until what it was given is what it gave --
    def _implicit_step(self, n: int, t: float) -> StepEnd | None:
        """Every component steps from t with its inputs held at the values the step ends with
        (zoh) or the mean of those and the values at t (linear), found by iteration: each
        evaluation restores the FMU states saved at t, steps every component and solves the
        loops at t + h; the unknowns are the exchanged continuous outputs at t + h."""
        plan, bus = self.plan, self.bus
        comps = [item.component for item in plan]
        states = [c.slave.getFMUState() for c in comps]
        y0 = bus.copy()
        free = self.step_free
        held = y0.copy()
        linear = self.base.linear
        span = plan[0].component.step_size.value
        first = [True]

        def evaluate(u: np.ndarray) -> np.ndarray:
            if not first[0]:
                for c, st in zip(comps, states):
                    c.slave.setFMUState(st)
                self.stats.redone += 1
            first[0] = False
            bus[:] = y0
            held[free] = 0.5 * (y0[free] + u) if linear else u
            for item in plan:
                comp = item.component
                if item.inputs is not None:
                    item.inputs[:] = held[item.sources]
                    comp.time = t
                    status = item.set_inputs(*item.set_args)
                    if status:
                        comp.check(status, item.slot.inputs.set_call.name)
                comp.time = item.step_time.value = t
                status = item.do_step(*item.step_args)
                if status and comp.check(status, comp.step_call.name) == DISCARD:
                    raise _Ended(self.base._discarded(tuple(item), t))
                if item.get_outputs is not None:
                    status = item.get_outputs(*item.get_args)
                    if status:
                        comp.check(status, item.slot.outputs.get_call.name)
                if item.terminate is not None and item.terminate.value:
                    raise _Ended(self.base._terminated(comp, t, span, comp.last_successful_time,
                                                       "fmi3DoStep terminateSimulation"))
            end = self._solve(t + span, f"communication point {n + 1}")
            if end is not None:
                raise _Ended(end)
            return bus[free].copy()

        try:
            with np.errstate(over="ignore", invalid="ignore"):
                u, r, iterations = self._iterate(y0[free].copy(), evaluate, "step")
        except _Ended as ended:
            return ended.end
        finally:
            for c, st in zip(comps, states):
                try:
                    c.slave.freeFMUState(st)
                except Exception:  # noqa: BLE001 - an FMU that failed; the run is ending
                    pass
        s = self.stats
        s.steps += 1
        s.step_iterations += iterations
        s.max_step_iterations = max(s.max_step_iterations, iterations)
        if not self._converged(r, u):
            scaled = self._scaled(r, u)
            k = int(np.argmax(np.where(np.isfinite(scaled), scaled, np.inf)))
            name = self.free_names[k]
            self.failure = (f"the step from t={t:.6g} s to {t + span:.6g} s (communication point {n + 1}) did not "
                            f"converge: {name} at its end changed by {float(r[k]):.6g} (scaled "
                            f"{float(scaled[k]):.3g} > master.coupling_tolerance {self.tolerance:g}) after "
                            f"{iterations} iterations of {self.method}, each redoing the step from the FMU states "
                            "saved at its start; a smaller master.step converges faster")
            return StepEnd(ExitReason.NOT_CONVERGED, self.failure, True)
        return None

    # -- the iteration ------------------------------------------------------------
    @staticmethod
    def _give(item: PlanItem, values: np.ndarray, t: float) -> None:
        """Set item's inputs from `values` (already filled) and read its outputs."""
        comp = item.component
        comp.time = t
        status = item.set_inputs(*item.set_args)
        if status:
            comp.check(status, item.slot.inputs.set_call.name)
        if item.get_outputs is not None:
            status = item.get_outputs(*item.get_args)
            if status:
                comp.check(status, item.slot.outputs.get_call.name)

    def _evaluate(self, u: np.ndarray, t: float) -> np.ndarray:
        """g(u): the tears' sources after a pass through the loop with the tears at u."""
        bus = self.bus
        for _ in range(self.passes):
            for item, tears in self.sweep:
                values = item.inputs
                values[:] = bus[item.sources]
                for pos, k in tears:
                    values[pos] = u[k]
                self._give(item, values, t)
        self.stats.evaluations += 1
        return bus[self.src].copy()

    def _scaled(self, r: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.abs(r) / (1.0 + np.abs(u))

    def _solve(self, t: float, where: str) -> StepEnd | None:
        """Solve the loops at time t; None, or the StepEnd of a loop that did not converge."""
        if not self.tear_names:
            return None  # no loop (master.coupling_scope = step on a system without one)
        u = self.bus[self.src].copy()  # the sources' outputs now: the first guess
        with np.errstate(over="ignore", invalid="ignore"):
            u, r, iterations = self._iterate(u, lambda v: self._evaluate(v, t), "point")
        scaled = self._scaled(r, u)
        worst = float(np.max(scaled)) if scaled.size else 0.0
        s = self.stats
        s.points += 1
        s.iterations += iterations
        if iterations > s.max_iterations:
            s.max_iterations, s.max_at = iterations, t
        if not (worst <= self.tolerance):
            k = int(np.argmax(np.where(np.isfinite(scaled), scaled, np.inf)))
            s.residual = s.max_residual = worst if math.isfinite(worst) else math.inf
            hint = ("; fixed-point iteration diverges where the loop gain exceeds 1: try master.coupling_method = "
                    "\"newton\" or a master.coupling_relaxation below 1" if self.method == "fixed-point" else "")
            grew = (f", stopped where the next tear values would exceed master.divergence_limit {self.limit:g}"
                    if iterations < self.max_iterations and math.isfinite(worst) else "")
            self.failure = (f"{self.loops[self.tear_loop[k]]} did not converge at t={t:.6g} s ({where}): "
                            f"residual {float(r[k]):.6g} in {self.tear_names[k]} (scaled {worst:.3g} > "
                            f"master.coupling_tolerance {self.tolerance:g}) after {iterations} iterations "
                            f"of {self.method}{grew}{hint}")
            return StepEnd(ExitReason.NOT_CONVERGED, self.failure, True)
        s.residual = worst
        s.max_residual = max(s.max_residual, worst)
        for item in self.after:  # downstream of the loops: the solved values once more
            item.inputs[:] = self.bus[item.sources]
            self._give(item, item.inputs, t)
        return None

    def _converged(self, r: np.ndarray, u: np.ndarray) -> bool:
        tol = self.tolerance  # a few tears: plain floats are faster than numpy's small arrays
        return all(abs(ri) <= tol * (1.0 + abs(ui)) for ri, ui in zip(r.tolist(), u.tolist()))

    def _iterate(self, u: np.ndarray, evaluate, key: str) -> tuple[np.ndarray, np.ndarray, int]:
        """Solve evaluate(u) = u from u by master.coupling_method: (u, residual, iterations)."""
        if self.method == "newton":
            return self._newton(u, evaluate, key)
        return self._fixed_point(u, evaluate)

    def _fixed_point(self, u: np.ndarray, evaluate) -> tuple[np.ndarray, np.ndarray, int]:
        w = self.relaxation
        r = evaluate(u) - u
        k = 0
        while not self._converged(r, u) and k < self.max_iterations and self._within(u + w * r):
            u = u + w * r
            r = evaluate(u) - u
            k += 1
        return u, r, k

    def _within(self, u: np.ndarray) -> bool:
        limit = self.limit
        return all(abs(ui) <= limit for ui in u.tolist())

    def _newton(self, u: np.ndarray, evaluate, key: str) -> tuple[np.ndarray, np.ndarray, int]:
        """Quasi-Newton: the Jacobian of r by finite differences, kept from point to point with
        Broyden's updates, and made anew when a step with a kept one does not halve the residual."""
        r = evaluate(u) - u
        k = 0
        jac, fresh = self._jacobians.get(key), False
        while not self._converged(r, u) and k < self.max_iterations and self._within(u + r):
            if jac is None:  # by finite differences, one evaluation per tear
                jac, fresh = np.empty((u.size, u.size)), True
                for j in range(u.size):
                    du = FD_STEP * max(1.0, abs(u[j]))
                    v = u.copy()
                    v[j] += du
                    jac[:, j] = ((evaluate(v) - v) - r) / du
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                step = np.linalg.lstsq(jac, -r, rcond=None)[0]
            u_new = u + step
            if not self._within(u_new):
                break
            r_new = evaluate(u_new) - u_new
            k += 1
            ss = float(step @ step)
            if not fresh and not np.max(np.abs(r_new)) <= 0.5 * np.max(np.abs(r)):
                jac = None  # a kept Jacobian no longer fits: made anew at the next iteration
            elif ss > 0:  # Broyden's update: the secant through the last two points
                jac += np.outer((r_new - r) - jac @ step, step) / ss
            u, r = u_new, r_new
        self._jacobians[key] = jac
        return u, r, k
