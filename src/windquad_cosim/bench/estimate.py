"""The cost of the error estimate (master/richardson.py) as a ratio of the plain run: the
paper's straight line (40 s at 10 ms, the standard wiring) run plain and with
master.error_estimate = "richardson", each as a campaign worker runs it (instances from a
pool, so a later run resets rather than loads), best of --repeat, interleaved. Run by
`make bench` after the campaign throughput."""

from __future__ import annotations

import time

from ..master.component import InstancePool
from ..master.execution import Simulation
from ..master.richardson import pointwise, run_fine
from ..master.system import load_system
from ..paths import project_root

BEGIN, END = "<!-- bench:estimate -->", "<!-- /bench:estimate -->"
SCENARIO = "experiments/straight_line.toml"


def _plain(spec, pool) -> tuple[float, object]:
    t0 = time.perf_counter()
    with Simulation(spec, pool=pool) as sim:
        table = sim.run()
    return time.perf_counter() - t0, table


def measure(repeat: int = 5, stop_time: float = 40.0) -> dict:
    """Best wall seconds of the plain run, of the estimate's second pass and of the
    pointwise estimate, and the ratio (plain + estimate) / plain."""
    spec = load_system(project_root() / SCENARIO, {"master.stop_time": stop_time,
                                                  "master.error_estimate": "richardson"})
    pool = InstancePool()
    best = {"plain_s": float("inf"), "fine_s": float("inf"), "pointwise_s": float("inf")}
    try:
        _plain(spec, pool)  # warm-up: loading, pyarrow's first table
        for _ in range(repeat):
            plain, table = _plain(spec, pool)
            fine = run_fine(spec, pool)
            t0 = time.perf_counter()
            pointwise(table, fine.table, spec.master.error_order)
            best["plain_s"] = min(best["plain_s"], plain)
            best["fine_s"] = min(best["fine_s"], fine.seconds)
            best["pointwise_s"] = min(best["pointwise_s"], time.perf_counter() - t0)
    finally:
        pool.close()
    best["ratio"] = (best["plain_s"] + best["fine_s"] + best["pointwise_s"]) / best["plain_s"]
    best["steps"] = round(stop_time / spec.master.step)
    return best


def section(r: dict, command: str) -> str:
    ms = 1e3
    return "\n".join([
        BEGIN, "## Cost of the error estimate (`windquad_cosim.bench.estimate`)", "",
        f"The straight line ({r['steps']} steps of 10 ms, the standard wiring), as a campaign worker runs it "
        "(instances reset from a pool), best of the repeats; command `" + command + "`.", "",
        "| plain run [ms] | half-step pass [ms] | pointwise estimate [ms] | run with its estimate / plain run |",
        "|---:|---:|---:|---:|",
        f"| {r['plain_s'] * ms:.1f} | {r['fine_s'] * ms:.1f} | {r['pointwise_s'] * ms:.2f} | {r['ratio']:.2f} |",
        "", "The half-step pass has twice the steps; the plain run's set-up (interface check, reset, "
        "initialisation, recording) is shared by neither, so the ratio is somewhat below 3.", END]) + "\n"
