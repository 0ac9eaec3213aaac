"""Campaign throughput: 600 runs of the sinusoid scenario (experiments/paper_sinusoid.toml,
static + sinusoidal wind, adaptive + sliding mode, 60 s at 10 ms, no error estimate) on
1 and 2 local workers, in runs per second end to end, the CPU time per run of the
main process and of the workers (what bounds the throughput of two cores), and the
fixed cost of a run: starting a worker process, loading the FMUs (a worker's first
run) or resetting the instances (every later run), initialising, and measuring and
writing the series. Run by `make bench` after the master benchmark."""

from __future__ import annotations

import os
import resource
import statistics
import tempfile
import time
from pathlib import Path

import pandas as pd

from ..campaign.experiment import load_experiment
from ..campaign.runner import CampaignOptions, run_campaign
from ..paths import project_root

BEGIN, END = "<!-- bench:campaign -->", "<!-- /bench:campaign -->"
SCENARIO = "experiments/paper_sinusoid.toml"  # in the project; made absolute when used


def experiment_text(runs: int) -> str:
    return f"""extends = "{project_root() / SCENARIO}"
[campaign]
name = "bench_campaign"
[master]
error_estimate = "none"  # the plain run (the estimate's cost is its own section)
[components.wind.parameters]
a_x = 1.0
a_y = 1.0
[components.controller.parameters]
sliding = true
[design]
method = "lhs"
samples = {runs}
seed = 1
[design.ranges]
"wind.w0_x" = [-4.0, 4.0]
"wind.w0_y" = [-4.0, 4.0]
"""


def _cpu(who: int) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def worker_start_s(repeats: int = 3) -> float:
    """The median time to start a worker process (spawn, imports) until it is ready."""
    from ..campaign.supervisor import Supervisor

    times = []
    for _ in range(repeats):
        sup = Supervisor()
        t0 = time.perf_counter()
        sup.start()
        times.append(time.perf_counter() - t0)
        sup.stop()
    return statistics.median(times)


def measure(workers: tuple[int, ...] = (1, 2), runs: int = 600) -> list[dict]:
    """One campaign per worker count, each from scratch (workers started, FMUs loaded)."""
    from ..campaign.thread_supervisors import stop_all

    rows = []
    start = worker_start_s()
    with tempfile.TemporaryDirectory(prefix="windquad-bench-") as tmp:
        path = Path(tmp) / "bench_campaign.toml"
        path.write_text(experiment_text(runs))
        exp = load_experiment(path)
        for n in workers:
            main0, kids0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            result = run_campaign(exp, CampaignOptions(out_dir=Path(tmp) / f"w{n}", workers=n, progress=False,
                                                       fresh=True))
            wall = time.perf_counter() - t0
            stop_all()  # the workers have ended: their CPU time is counted
            main, kids = _cpu(resource.RUSAGE_SELF) - main0, _cpu(resource.RUSAGE_CHILDREN) - kids0
            table = pd.read_parquet(result.directory / "runs.parquet")
            assert (table.status == "completed").all(), table.status.value_counts()
            loaded, reset = table[~table.reused], table[table.reused]
            rows.append({
                "workers": n, "runs": len(table), "wall_s": wall, "runs_per_s": len(table) / wall,
                "main_cpu_s": main / len(table), "worker_cpu_s": kids / len(table), "worker_start_s": start,
                "step_s": statistics.median(table.step_s),
                "load_setup_s": statistics.median(loaded.setup_s) if len(loaded) else float("nan"),
                "reset_setup_s": statistics.median(reset.setup_s) if len(reset) else float("nan"),
                "init_s": statistics.median(table.init_s), "write_s": statistics.median(table.write_s),
                "wall_time_s": statistics.median(table.wall_time_s), "loads": len(loaded),
            })
    return rows


def section(rows: list[dict], command: str) -> str:
    import datetime as _dt
    import platform

    ms = 1e3
    lines = [BEGIN, "## Campaign throughput (`windquad_cosim.bench.campaign`)", "",
             f"{rows[0]['runs']} runs of the sinusoid scenario (60 s at 10 ms, adaptive + sliding mode, "
             "static + sinusoidal wind, no error estimate; Latin hypercube over the static wind), local executor, "
             "end to end from scratch (worker processes started, FMUs extracted and loaded) for each worker count. "
             f"{_dt.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}, {platform.machine()}, nproc "
             f"{os.cpu_count()}, load average {os.getloadavg()[0]:.1f} at the end; command `{command}`.", "",
             "| workers | campaign wall [s] | runs/s | speed-up | CPU per run, main process [ms] | "
             "CPU per run, workers [ms] | two-core bound [runs/s] | median run [ms] | of which stepping [ms] | "
             "load + set values, first run of a worker [ms] | reset + set values, later runs [ms] | "
             "initialise [ms] | metrics + write series [ms] |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    base = rows[0]["runs_per_s"]
    for r in rows:
        bound = 2.0 / (r["main_cpu_s"] + r["worker_cpu_s"])
        lines.append(f"| {r['workers']} | {r['wall_s']:.2f} | {r['runs_per_s']:.1f} | {r['runs_per_s'] / base:.2f} | "
                     f"{r['main_cpu_s'] * ms:.2f} | {r['worker_cpu_s'] * ms:.1f} | {bound:.0f} | "
                     f"{r['wall_time_s'] * ms:.1f} | {r['step_s'] * ms:.1f} | {r['load_setup_s'] * ms:.1f} "
                     f"({r['loads']} runs) | {r['reset_setup_s'] * ms:.2f} | {r['init_s'] * ms:.2f} | "
                     f"{r['write_s'] * ms:.1f} |")
    start = rows[0]["worker_start_s"]
    lines += ["", f"Starting a worker process (spawn, imports, until it is ready) takes {start:.2f} s "
              "(median of three), once per worker and campaign. Medians over the runs, from the timing columns of "
              "runs.parquet (`setup_s`, `init_s`, `step_s`, `write_s`, `wall_time_s`, and `reused`, which tells a "
              "reset from a load); CPU times from getrusage of the main process and of its ended worker processes, "
              "start-up included. The two-core bound is 2 / (CPU per run): the throughput two cores reach when "
              "nothing else runs. The campaign wall time includes starting the worker processes and writing "
              "runs.parquet, manifest.json and the journal; no report is drawn.", END]
    return "\n".join(lines) + "\n"
