"""Benchmark: the project's master against a naive fmpy loop and libcosim.

    make bench        # = python -m windquad_cosim.bench
    python -m windquad_cosim.bench [--stop-time 60] [--step 0.001] [--repeat 3] [--out results/bench/BENCHMARKS.md]

One run, the same FMUs (the project's FMI 2.0 build), the straight-line
scenario (scenario.py) with the controller's sample period h_c set to the
communication step, so every component steps every step. All loops run once,
untimed, on a short run first (the first Simulation.run() of a process pays
pyarrow's one-time set-up, some 0.2-0.4 s, in Simulation.table()); then every
loop runs --repeat times, interleaved, and the best, median and worst are
reported, with ratios best against best. Microseconds per communication step,
stepping loop only.

The loops: the project's master, in its native kernel and its Python loop, and
its floor (master.py), a naive fmpy loop, libcosim and ecos (peers.py); their
final states are compared (agreement.py) and the section of
results/bench/BENCHMARKS.md is written (report.py; `make bench-publish` writes the
tracked BENCHMARKS.md instead). Then the campaign
throughput (campaign.py).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..paths import project_root
from .agreement import checks
from .master import micro_profile, profile_master, run_call_cost, run_floor, run_master
from .peers import ecos_missing, have_libcosim, run_ecos, run_libcosim, run_naive
from .report import DEFAULT_OUT, PUBLISHED, command_line, report, write_section
from .scenario import DEFAULT_SYSTEM, Timing, make_spec, steps_of


# -- the whole benchmark ------------------------------------------------------------
def measure(system: Path | str | None = None, stop_time: float = 60.0, step: float = 1e-3, repeat: int = 3,
            libcosim: bool = True, warmup: bool = True, ecos: bool = True,
            progress=None) -> tuple[dict[str, list[Timing]], dict[str, Timing]]:
    """Every loop `repeat` times, interleaved (after one short untimed pass
    of each when warmup). Returns (all timings by loop, the last result of
    each loop, with its final state, plus the libcosim run with observer)."""
    def loops(stop: float) -> list[tuple[str, object]]:
        gs = make_spec(system, stop, step, "gauss-seidel")
        jac = make_spec(system, stop, step, "jacobi")
        out = [("native-gauss-seidel", lambda: run_master(gs, "native")),
               ("native-jacobi", lambda: run_master(jac, "native")),
               ("master-gauss-seidel", lambda: run_master(gs)), ("floor-gauss-seidel", lambda: run_floor(gs)),
               ("master-jacobi", lambda: run_master(jac)), ("floor-jacobi", lambda: run_floor(jac)),
               ("call-cost", lambda: run_call_cost(gs)),
               ("naive-fmpy", lambda: run_naive(gs))]
        if libcosim:
            out.append(("libcosim", lambda: run_libcosim(jac)))
            if hasattr(os, "sched_setaffinity"):
                out.append(("libcosim-pinned", lambda: run_libcosim(jac, pin=True)))
        if ecos:
            out.append(("ecos", lambda: run_ecos(jac)))
            if hasattr(os, "sched_setaffinity"):
                out.append(("ecos-pinned", lambda: run_ecos(jac, pin=True)))
        return out

    if warmup:  # first calls into numpy, ctypes and the FMUs in a process run slow
        if progress:
            progress("warm-up (untimed)")
        for _, fn in loops(step * min(steps_of(make_spec(system, stop_time, step)), 500)):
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="python -m windquad_cosim.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--system", default=str(project_root() / DEFAULT_SYSTEM),
                   help="experiment file (default: straight_line.toml)")
    p.add_argument("--stop-time", type=float, default=60.0, help="simulated seconds (default 60)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step and controller h_c (default 0.001)")
    p.add_argument("--repeat", type=int, default=3, help="repeats per loop, best is reported (default 3)")
    p.add_argument("--out", default=str(project_root() / DEFAULT_OUT),
                   help=f"markdown file whose bench:master section is (re)written (default {DEFAULT_OUT}; "
                        f"`make bench-publish` gives {PUBLISHED}); '-' for none")
    p.add_argument("--no-libcosim", action="store_true", help="skip libcosim")
    p.add_argument("--no-ecos", action="store_true", help="skip ecos")
    p.add_argument("--no-campaign", action="store_true", help="skip the campaign throughput benchmark")
    p.add_argument("--profile", action="store_true",
                   help="also print a cProfile of the Gauss-Seidel master (a separate run, not timed)")
    args = p.parse_args(argv)
    use_libcosim = not args.no_libcosim and have_libcosim()
    if not args.no_libcosim and not use_libcosim:
        print("libcosimpy is not installed: libcosim skipped", file=sys.stderr)
    use_ecos = not args.no_ecos and ecos_missing() is None
    if not args.no_ecos and not use_ecos:
        print(f"ecos skipped: {ecos_missing()}", file=sys.stderr)
    load_before = os.getloadavg()[0]
    timings, final = measure(args.system, args.stop_time, args.step, args.repeat, use_libcosim, ecos=use_ecos,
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
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        write_section(Path(args.out), section)
        print(f"wrote {args.out}", file=sys.stderr)
    from . import estimate as bench_estimate

    print("cost of the error estimate ...", file=sys.stderr, flush=True)
    text = bench_estimate.section(bench_estimate.measure(), command_line(argv))
    print(text)
    if args.out != "-":
        write_section(Path(args.out), text, bench_estimate.BEGIN, bench_estimate.END)
    if not args.no_campaign:
        from . import campaign as bench_campaign

        print("campaign throughput ...", file=sys.stderr, flush=True)
        text = bench_campaign.section(bench_campaign.measure(), command_line(argv))
        print(text)
        if args.out != "-":
            write_section(Path(args.out), text, bench_campaign.BEGIN, bench_campaign.END)
    return 0 if all(c.ok for c in checks(final)) else 1
