"""Campaigns at scale (issue #14, parts 4 and 5), each figure printed as measured:

    python -m windquad_cosim.bench.scale dry-run 100000     # `run-campaign --dry-run`: wall time, peak RSS
    python -m windquad_cosim.bench.scale campaign 10000 DIR # a local 2-worker LHS campaign into DIR: wall
                                                            # time, runs/s, peak RSS of main and workers
    python -m windquad_cosim.bench.scale resume 10000 DIR   # the same command again: nothing to do
    python -m windquad_cosim.bench.scale scheduler          # Dask's cost per task (no-op tasks, LocalCluster)
    python -m windquad_cosim.bench.scale metrics-only 100000 DIR [STOP]  # [campaign] series = false, runs of
                                                            # STOP s (default 5): time, peak RSS, file count,
                                                            # then the resume and the dry run at that size
    python -m windquad_cosim.bench.scale series 5000 DIR [STOP]  # the same runs writing their series: runs/s

The design is bench/campaign.py's sinusoid LHS (60 s at 10 ms, adaptive + sliding
mode) with N samples. Not part of `make bench`: the 10,000-run campaign takes minutes.
The experiment file and the results go to DIR, by default build/bench/scale/ of the
project (never the current directory: an input left at the repository's root is refused
by tests/test_repository.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from ..paths import project_root
from .campaign import experiment_text


def _experiment(runs: int, folder: Path) -> Path:
    path = folder / f"scale_{runs}.toml"
    path.write_text(experiment_text(runs).replace('name = "bench_campaign"', f'name = "scale_{runs}"'))
    return path


def dry_run(runs: int, folder: Path) -> str:
    path = _experiment(runs, folder)
    wall, peak = _timed([str(Path(sys.executable).parent / "windquad"), "run-campaign", str(path), "--dry-run",
                         "--out-dir", str(folder / "results")])
    return f"dry run of {runs} runs: {wall:.2f} s, peak RSS {peak}"


def _rss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    except (OSError, StopIteration, ValueError):
        return 0


def _children(pid: int) -> list[int]:
    """The child processes of every thread of pid (the workers are started by the runner threads)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(p) for p in (task / "children").read_text().split()]
        except OSError:
            continue
    return out


def campaign(runs: int, folder: Path) -> str:
    from ..campaign.experiment import load_experiment
    from ..campaign.runner import CampaignOptions, run_campaign

    peak = {"main": 0, "worker": 0}
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.5):
            peak["main"] = max(peak["main"], _rss_kb(os.getpid()))
            peak["worker"] = max([peak["worker"], *(_rss_kb(p) for p in _children(os.getpid()))])

    threading.Thread(target=watch, daemon=True).start()
    t0 = time.perf_counter()
    exp = load_experiment(_experiment(runs, folder))
    loaded = time.perf_counter() - t0
    result = run_campaign(exp, CampaignOptions(out_dir=folder / "results", workers=2, progress=False))
    wall = time.perf_counter() - t0
    done.set()
    return (f"campaign of {runs} runs: load {loaded:.2f} s, {wall:.1f} s for {result.ran} runs "
            f"({result.ran / wall:.1f} runs/s), counts {result.counts}; peak RSS main {peak['main'] / 1024:.0f} MB, "
            f"largest worker {peak['worker'] / 1024:.0f} MB")


def _short_experiment(runs: int, folder: Path, stop: float, series: bool) -> Path:
    name = f"{'metrics_only' if not series else 'series'}_{runs}"
    path = folder / f"{name}.toml"
    text = experiment_text(runs).replace('name = "bench_campaign"', f'name = "{name}"\nseries = {str(series).lower()}')
    path.write_text(text.replace('[master]\n', f'[master]\nstop_time = {stop!r}\n', 1))
    return path


def short_campaign(runs: int, folder: Path, stop: float = 5.0, series: bool = False) -> str:
    """A 2-worker campaign of runs of `stop` s of the standard wiring: wall time, runs/s, peak RSS of
    the main process and the largest worker, the files in its results folder; without series, the
    resume (nothing to do, in process) and `run-campaign --dry-run` (a process) at that size."""
    from ..campaign.experiment import load_experiment
    from ..campaign.runner import CampaignOptions, run_campaign

    path = _short_experiment(runs, folder, stop, series)
    peak = {"main": 0, "worker": 0}
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.5):
            peak["main"] = max(peak["main"], _rss_kb(os.getpid()))
            peak["worker"] = max([peak["worker"], *(_rss_kb(p) for p in _children(os.getpid()))])

    threading.Thread(target=watch, daemon=True).start()
    t0 = time.perf_counter()
    exp = load_experiment(path)
    options = CampaignOptions(out_dir=folder / "results", workers=2, progress=False)
    result = run_campaign(exp, options)
    wall = time.perf_counter() - t0
    done.set()
    files = sum(1 for p in result.directory.rglob("*") if p.is_file())
    lines = [f"{'series-writing' if series else 'metrics-only'} campaign of {runs} runs of {stop:g} s: {wall:.1f} s "
             f"for {result.ran} runs ({result.ran / wall:.1f} runs/s), counts {result.counts}; peak RSS main "
             f"{peak['main'] / 1024:.0f} MB, largest worker {peak['worker'] / 1024:.0f} MB; {files} files in "
             f"{result.directory}"]
    if not series:
        t1 = time.perf_counter()
        again = run_campaign(load_experiment(path), options)
        lines.append(f"resume of the finished campaign (load + nothing to run, in process): "
                     f"{time.perf_counter() - t1:.2f} s, ran {again.ran}")
        # on the campaign's folder (without --out-dir it read ./results, which holds no such campaign)
        wall, peak = _timed([str(Path(sys.executable).parent / "windquad"), "run-campaign", str(path), "--dry-run",
                             "--out-dir", str(options.out_dir)])
        lines.append(f"run-campaign --dry-run at {runs} runs: {wall:.2f} s, peak RSS {peak}")
    return "\n".join(lines)


def _timed(command: list[str]) -> tuple[float, str]:
    """A command's wall time and peak RSS, the RSS by /usr/bin/time (the children's ru_maxrss of this
    process starts a forked child at this process's own size: it said 1.4 GB of a 220 MB dry run)."""
    timer = Path("/usr/bin/time")
    prefix = [str(timer), "-f", "%M"] if timer.is_file() else []
    t0 = time.perf_counter()
    done = subprocess.run(prefix + command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    last = done.stderr.strip().splitlines()[-1:] if prefix else []
    peak = f"{int(last[0]) / 1024:.0f} MB" if last and last[0].isdigit() else "(no /usr/bin/time)"
    return wall, peak


def scheduler(tasks: int = 2000) -> str:
    from distributed import Client, wait

    from ..campaign.executors import local_cluster

    with local_cluster(2) as cluster, Client(cluster) as client:
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            futures = client.map(_noop, range(tasks), pure=False)
            wait(futures)
            best = min(best, (time.perf_counter() - t0) / tasks)
            del futures
    return f"Dask per-task cost (no-op tasks, 2 workers x 1 thread, best of 3): {best * 1e3:.2f} ms"


def _noop(x):
    return x


def default_folder() -> Path:
    """Where the benchmark writes its experiment and results when no DIR is given: under build/."""
    return project_root() / "build" / "bench" / "scale"


def main(argv: list[str]) -> None:
    what = argv[0]
    if what == "scheduler":
        print(scheduler())
        return
    runs = int(argv[1])
    folder = Path(argv[2]) if len(argv) > 2 else default_folder()
    folder.mkdir(parents=True, exist_ok=True)
    if what == "dry-run":
        print(dry_run(runs, folder))
    elif what in ("campaign", "resume"):
        print(campaign(runs, folder))
    elif what in ("metrics-only", "series"):
        print(short_campaign(runs, folder, float(argv[3]) if len(argv) > 3 else 5.0, series=what == "series"))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main(sys.argv[1:])
