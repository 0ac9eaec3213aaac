"""Adaptive communication step (master.step_control = "adaptive"): step doubling with
FMU state rollback.

From a communication point t the run saves every FMU's state (fmi2GetFMUstate /
fmi3GetFMUState) and the master's bus, takes one step of H, restores, and takes two
steps of H/2. Their difference on master.error_variables estimates the local error of
the step, E = max |y_H - y_{H/2,H/2}|. The two half steps are kept when
E <= tolerance H / (stop - start) (the tolerance spread over the run, so that the local
errors add up to at most it), and the next step is
H * clamp(0.9 (tolerance H / (T E))^(1/(p+1)), 1/2, 2) with p = master.error_order;
otherwise the state is restored and the step is tried again at H/2. Every step is
record.interval / 2^j (at most the interval, at least record.interval / 2^16), so each
recording time is a communication point, and master.step is the first.

master.step_parameters (the controller's h_c) follow the step: they must be tunable, and
an FMU takes a new value at its next sample. Needed: FMU state get/set in every FMU,
every step_multiple 1, zoh extrapolation, no inputs or outputs other than Float64 scalars.

Cost: an accepted step of H takes three component steps (one of H, two of H/2) and a state
save; a rejected one two more. The run's table records every record.interval like a fixed-step
run; `AdaptiveRun.steps` lists the accepted steps (t, H), `calls` the steps of each FMU.

AdaptiveStep is this step control as the execution takes it (step_control.py): it holds
master.tolerance, error_variables, error_order and step_parameters."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pyarrow as pa

from ...errors import ExitReason, FmuError
from ..fmi import capability
from ..system.description import MasterSettings, SystemSpec
from ..system.names import split_endpoint
from .coupling import can_save_state
from .step_control import StepControl, Stepped

MAX_HALVINGS = 16


def adaptive_problems(spec: SystemSpec, fmus: dict, control: "AdaptiveStep") -> list[str]:
    """Why this system cannot step adaptively (empty: it can)."""
    m, out = spec.master, []
    if m.extrapolation != "zoh":
        out.append("master.step_control = adaptive needs master.extrapolation = zoh")
    out += [f"component '{n}': step_multiple {c.step_multiple} (adaptive stepping needs 1)"
            for n, c in spec.components.items() if c.step_multiple != 1]
    out += [f"component '{n}': its FMU cannot get and set its state (canGetAndSetFMUstate): no rollback"
            for n, f in fmus.items() if not can_save_state(f)]
    out += [f"component '{n}': {f.path.name} declares canHandleVariableCommunicationStepSize = false: it needs "
            "one communication step size, which the adaptive step control varies"
            for n, f in fmus.items() if not capability(f, "canHandleVariableCommunicationStepSize")]
    for name in control.step_parameters:
        comp, param = split_endpoint(name) or (name, "")
        var = fmus[comp].variables.get(param) if comp in fmus else None
        if var is None or var.variability != "tunable":
            out.append(f"master.step_parameters: {name} must be a tunable parameter to follow an adaptive step")
    if not control.error_variables:
        out.append("master.step_control = adaptive needs master.error_variables (the outputs whose error "
                   "the tolerance bounds, e.g. [\"plant.x\", \"plant.y\"])")
    return out


@dataclass
class AdaptiveRun:
    table: pa.Table
    status: str
    message: str = ""
    steps: list[tuple[float, float]] = field(default_factory=list)   # accepted (t, H)
    rejected: int = 0
    calls: int = 0          # doStep calls per component (each component steps alike)
    at_minimum: int = 0     # steps accepted at the minimum step with their error beyond the tolerance
    seconds: float = 0.0


def step_adaptively(sim, control: "AdaptiveStep") -> AdaptiveRun:
    """Advance an initialised Simulation (made with record=False) to its stop time with the
    adaptive step of control's settings (see the module docstring); the recording is the
    returned run's table."""
    t_wall = time.perf_counter()
    spec = sim.spec
    m = spec.master
    interval = float(spec.output_interval)
    t0, t_end = float(m.start_time), float(m.stop_time)
    span = t_end - t0
    names = [str(e) for e in spec.record if e in sim.recorded]
    rows: list[np.ndarray] = []
    times: list[float] = []
    out = AdaptiveRun(pa.table({}), ExitReason.COMPLETED.value)
    try:
        comps = [item.component for item in sim.plan]
        read_rec = sim.reader(names)
        read_err = sim.reader(list(control.error_variables))
        params = [(sim.components[c], p) for c, p in (split_endpoint(n) for n in control.step_parameters)]
        k = control.error_order

        def record(t: float) -> None:
            row = np.empty(len(names))
            read_rec(row)
            rows.append(row)
            times.append(t)

        def advance(t: float, h: float) -> bool:
            for comp, p in params:
                comp.set({p: h})
            for comp in comps:
                comp.step_size.value = h
            end = sim.algorithm.do_step(0, t)
            out.calls += 1
            if end is not None:
                out.status, out.message = end.reason.value, end.message
                return False
            return sim.check_divergence(at=t + h)

        record(t0)
        j = next(j for j in range(MAX_HALVINGS + 1) if interval / 2 ** j <= m.step * (1 + 1e-12))
        n_rec, i = 1, 0   # next recording index; i: steps of the current size taken since the last record
        t = t0
        while t < t_end - 1e-9 * interval:
            h = interval / 2 ** j
            states = [c.slave.getFMUState() for c in comps]
            bus = sim.bus.copy()
            y1 = np.empty(len(control.error_variables))
            y2 = np.empty_like(y1)
            ok = advance(t, h)
            read_err(y1)
            for c, s in zip(comps, states):
                c.slave.setFMUState(s)
            sim.bus[:] = bus
            ok = ok and advance(t, h / 2) and advance(t + h / 2, h / 2)
            read_err(y2)
            err = float(np.max(np.abs(y1 - y2))) if ok else math.inf
            allowed = control.tolerance * h / span
            if ok and (err <= allowed or j >= MAX_HALVINGS):
                out.at_minimum += err > allowed  # the tolerance cannot be met: said (minimum_step_warning)
                for c, s in zip(comps, states):
                    c.slave.freeFMUState(s)
                t = t0 + (n_rec - 1) * interval + (i + 1) * h
                i += 1
                out.steps.append((t - h, h))
                if abs(t - (t0 + n_rec * interval)) <= 1e-9 * interval:
                    t = t0 + n_rec * interval
                    record(t)
                    n_rec, i = n_rec + 1, 0
                grow = 0.9 * (allowed / err) ** (1.0 / (k + 1.0)) if err > 0 else 2.0
                if grow >= 2.0 and j > 0 and i % 2 == 0:  # only on a point of the coarser grid
                    j, i = j - 1, i // 2
                elif grow < 0.5 and j < MAX_HALVINGS:
                    j, i = j + 1, 2 * i
                continue
            if out.status != ExitReason.COMPLETED.value:
                break
            if not ok and sim.exit_reason is not None:
                out.status, out.message = sim.exit_reason.value, sim.exit_message
                break
            for c, s in zip(comps, states):  # rejected: back to t, half the step
                c.slave.setFMUState(s)
                c.slave.freeFMUState(s)
            sim.bus[:] = bus
            out.rejected += 1
            j, i = j + 1, 2 * i
    except FmuError as exc:
        out.status, out.message = ExitReason.ERROR.value, str(exc)
    out.table = _table(spec, sim.fmus, names, times, rows, out)
    out.seconds = time.perf_counter() - t_wall
    return out


def minimum_step_warning(run: AdaptiveRun, spec: SystemSpec, tolerance: float) -> str | None:
    """What a run whose steps fell to the minimum step without meeting the tolerance says; None: none did."""
    if not run.at_minimum:
        return None
    return (f"adaptive step: {run.at_minimum} of {len(run.steps)} steps were accepted at the minimum step "
            f"({float(spec.output_interval) / 2 ** MAX_HALVINGS:g} s, record.interval / 2^{MAX_HALVINGS}) with a "
            f"local error beyond master.tolerance = {tolerance:g}: the tolerance is not met there "
            "(raise it, or record less finely)")


@dataclass
class AdaptiveStep(StepControl):
    """master.step_control = "adaptive" with its settings (the master table's, by `of`)."""

    tolerance: float = 1e-3                                      # master.tolerance, over the whole run
    error_variables: list[str] = field(default_factory=list)     # the outputs whose local error it bounds
    error_order: float = 1.0                                     # p in the step's growth law
    step_parameters: list[str] = field(default_factory=list)     # tunable parameters that follow the step

    name = "adaptive"
    records = False  # it records every record.interval itself
    no_estimate = "an adaptive run has no error estimate (it bounds its own local error)"
    loop_reason = "master.step_control = adaptive (step doubling with rollback: the Python loop)"

    @classmethod
    def of(cls, master: MasterSettings) -> "AdaptiveStep":
        return cls(master.tolerance, list(master.error_variables), master.error_order, list(master.step_parameters))

    def settings(self) -> dict:
        return {"step_control": self.name, "tolerance": self.tolerance, "error_variables": list(self.error_variables),
                "error_order": self.error_order, "step_parameters": list(self.step_parameters)}

    def problems(self, spec: SystemSpec, fmus: dict) -> list[str]:
        return adaptive_problems(spec, fmus, self)

    def advance(self, sim, progress=None) -> Stepped:
        run = step_adaptively(sim, self)
        floor = minimum_step_warning(run, sim.spec, self.tolerance)
        return Stepped(ExitReason(run.status), run.message, run.table, warnings=[floor] if floor else [], adaptive=run)


def _table(spec: SystemSpec, fmus: dict, names: list[str], times: list[float], rows: list[np.ndarray],
           run: AdaptiveRun) -> pa.Table:
    """The recording as Simulation.table() gives it: time, step (the index on master.step's grid), the
    recorded columns with their units, the run's provenance, and the adaptive steps' summary."""
    import json

    from .provenance import PREFIX, provenance, series_fields, with_field_metadata

    m = spec.master
    t = np.array(times, dtype=float)
    data = {"time": pa.array(t, pa.float64()),
            "step": pa.array(np.rint((t - m.start_time) / m.step).astype(np.int64), pa.int64())}
    stacked = np.array(rows) if rows else np.zeros((0, len(names)))
    for col, name in enumerate(names):
        data[name] = pa.array(stacked[:, col], pa.float64())
    hs = [h for _, h in run.steps]
    meta = {"status": run.status, "message": run.message, "system": spec.name, "step": repr(m.step),
            "algorithm": m.algorithm, "extrapolation": m.extrapolation, **provenance(spec, fmus),
            PREFIX + "adaptive": json.dumps({"accepted": len(hs), "rejected": run.rejected, "calls": run.calls,
                                             "min_step": min(hs, default=math.nan),
                                             "max_step": max(hs, default=math.nan)})}
    table = pa.table(data, metadata={k: str(v) for k, v in meta.items()})
    return with_field_metadata(table, series_fields(spec, fmus, names))
