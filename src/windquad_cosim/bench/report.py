"""BENCHMARKS.md: the master benchmark's section, and the facts it states
(machine, software, revision, command)."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import shlex
import statistics
from pathlib import Path

from ..paths import project_root
from .agreement import checks
from .peers import ecos_version, libcosim_version
from .scenario import Timing

DEFAULT_OUT = "results/bench/BENCHMARKS.md"  # in the project; `make bench-publish` writes BENCHMARKS.md
PUBLISHED = "BENCHMARKS.md"  # tracked: written only when asked (--out BENCHMARKS.md)
BEGIN, END = "<!-- bench:master -->", "<!-- /bench:master -->"
COMMAND = "python -m windquad_cosim.bench"


def best(runs: list[Timing]) -> float:
    return min(t.us_per_step for t in runs)


def median(runs: list[Timing]) -> float:
    return statistics.median(t.us_per_step for t in runs)


def worst(runs: list[Timing]) -> float:
    return max(t.us_per_step for t in runs)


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
    except Exception as exc:  # libcosimpy not installed
        info["libcosim"] = f"not available ({type(exc).__name__})"
    try:
        info["ecos"] = ecos_version()
    except Exception as exc:  # ecospy not installed
        info["ecos"] = f"ecos not available ({type(exc).__name__})"
    from ..master.kernel import compiler
    cc = compiler()
    try:
        import subprocess
        info["cc"] = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (TypeError, OSError, IndexError):
        info["cc"] = "none"
    return info


def command_line(argv: list[str]) -> str:
    cmd = COMMAND + (" " + shlex.join(argv) if argv else "")
    return f"make bench  (runs: {cmd})" if os.environ.get("MAKELEVEL") and not argv else cmd


def revision() -> str:
    """HEAD, and whether the master's own files differ from it."""
    import subprocess

    def git(*a: str) -> str:
        return subprocess.run(["git", "-C", str(project_root()), *a], capture_output=True, text=True,
                              check=True).stdout.strip()
    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--", "src/windquad_cosim").splitlines()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    changed = sorted(Path(line[3:]).name for line in dirty if line[3:].endswith(".py")
                     and "bench/" not in line[3:])
    return head + (f" with uncommitted changes to {', '.join(changed)}" if changed else "")


METHOD = (
    "Method. Master: `Simulation(spec, record=False)`, `initialize()` untimed, then `run()` timed. "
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
    "to a tolerance. Native kernel: the same Simulation with `master.kernel = native` (master/kernel/kernel.c: "
    "the plan's C calls made from C, many steps per call); its final state must equal the Python master's "
    "exactly. ecos: ecospy over an SSP export of the same system (parameter set initialValues), init and the "
    "first step untimed, then `step(n - 1)` timed; unpinned and pinned to one CPU like libcosim; it adds up "
    "its time, so it is compared with the Jacobi master to a tolerance.")


def _facts(args, argv: list[str], n: int) -> list[str]:
    """The section's heading and its table of what was run where."""
    info = machine()
    return [BEGIN, "## Master (native kernel and Python loop) vs naive fmpy loop vs libcosim vs ecos "
            "(`windquad_cosim.bench`)", "",
            "| | |", "|---|---|",
            f"| date | {_dt.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')} |",
            f"| machine | {info['machine']}; load average {args.load[0]:.2f} before, {args.load[1]:.2f} after |",
            f"| software | Python {info['python']}, fmpy {info['fmpy']}, numpy {info['numpy']}, {info['libcosim']}, "
            f"{info['ecos']}, C compiler {info['cc']} |",
            f"| revision | {revision()} |",
            f"| command | `{command_line(argv)}` |",
            f"| scenario | {Path(args.system).name}, the project's FMI 2.0 FMUs, {args.stop_time:g} s at a "
            f"{args.step:g} s communication step ({n} steps), controller h_c = {args.step:g} s (every component "
            "steps every step); nothing recorded |",
            f"| statistics | microseconds per communication step of the stepping loop only (no instantiation, no "
            f"initialisation); best, median and worst of {args.repeat} interleaved repeats after an untimed "
            "warm-up; ratios are best against best |"]


def _loops(timings: dict[str, list[Timing]], final: dict[str, Timing], b: dict[str, float]) -> list[str]:
    """One row per loop, against both masters, and the ratios that matter."""
    gs, jac = b["master-gauss-seidel"], b["master-jacobi"]
    lines = ["", "| loop | best | median | worst | best / master GS | best / master Jacobi |",
             "|---|---:|---:|---:|---:|---:|"]

    def row(label: str, name: str) -> str:
        if name in timings:
            v, rest = b[name], f"{median(timings[name]):.2f} | {worst(timings[name]):.2f}"
        else:
            v, rest = final[name].us_per_step, "(1 run) |"
        return f"| {label} | {v:.2f} | {rest} | {v / gs:.2f} | {v / jac:.2f} |"

    for alg, label in (("gauss-seidel", "Gauss-Seidel"), ("jacobi", "Jacobi")):
        if f"native-{alg}" in timings:
            lines.append(row(f"project master, {label}, native kernel (`master.kernel = native`)", f"native-{alg}"))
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
    if "ecos" in timings:
        lines.append(row("ecos fixed step (SSP export), no observer", "ecos"))
        if "ecos-pinned" in timings:
            lines.append(row("ecos fixed step, process pinned to one CPU", "ecos-pinned"))
    lines += ["", f"- naive fmpy / master Gauss-Seidel = **{b['naive-fmpy'] / gs:.2f}x** (target: at least 2x)"]
    if "libcosim" in timings:
        lines.append(f"- libcosim / master Jacobi = **{b['libcosim'] / jac:.2f}x** best against best, "
                     f"{median(timings['libcosim']) / median(timings['master-jacobi']):.2f}x median against "
                     "median (target: > 1; both exchange Jacobi-like)")
        if "libcosim-pinned" in timings:
            lines.append(f"- libcosim pinned to one CPU / master Jacobi = **{b['libcosim-pinned'] / jac:.2f}x**")
    nat = b.get("native-jacobi")
    if nat is not None:
        lines.append(f"- native kernel Jacobi / Python master Jacobi = **{nat / jac:.2f}x**; "
                     f"Gauss-Seidel {b['native-gauss-seidel'] / gs:.2f}x")
        if "ecos" in timings:
            lines.append(f"- native kernel Jacobi / ecos unpinned = **{nat / b['ecos']:.3f}x** (target: <= 0.25x)")
        if "ecos-pinned" in timings:
            lines.append(f"- native kernel Jacobi / ecos pinned = **{nat / b['ecos-pinned']:.3f}x** "
                         "(target: <= 0.5x)")
        if "libcosim-pinned" in timings:
            lines.append(f"- native kernel Jacobi / libcosim pinned = **{nat / b['libcosim-pinned']:.3f}x**")
    return lines


def _breakdown(b: dict[str, float]) -> list[str]:
    """Where the master's time goes: FMU calls (the floor) against the master's own work."""
    gs, jac = b["master-gauss-seidel"], b["master-jacobi"]
    fg, fj, cc = b["floor-gauss-seidel"], b["floor-jacobi"], b["call-cost"]

    def pct(x: float, of: float) -> str:
        return f"{x:.2f} ({100 * x / of:.0f} %)"

    return ["", "Where the master's time goes (us/step, best; the sub-rows are differences of bests, so noise "
            "of a few tenths):", "",
            "| | Gauss-Seidel | Jacobi |", "|---|---:|---:|",
            f"| master, total | {gs:.2f} | {jac:.2f} |",
            f"| inside FMU calls = floor loop (the master's 10 ctypes calls per step, nothing else) | "
            f"{pct(fg, gs)} | {pct(fj, jac)} |",
            f"| - of which the ctypes calls themselves (the same 10 calls as fmi2GetReal with nvr = 0) | "
            f"{pct(cc, gs)} | |",
            f"| - of which the FMUs' own work (floor - call cost) | {pct(fg - cc, gs)} | |",
            *([f"| native kernel, total: the same calls from C (no ctypes cost) plus its own loop; the "
               f"real floor of any master (floor - call cost overstates the FMUs' work: an nvr = 0 call "
               f"through ctypes costs less than one with values) | "
               f"{b['native-gauss-seidel']:.2f} | {b['native-jacobi']:.2f} |"] if "native-jacobi" in b else []),
            f"| master overhead = total - floor: moving values (numpy), status checks, divergence check, "
            f"observers, the Python loop | {pct(gs - fg, gs)} | {pct(jac - fj, jac)} |"]


def report(timings: dict[str, list[Timing]], final: dict[str, Timing], args, argv: list[str]) -> str:
    """The bench:master section of BENCHMARKS.md, delimited by BEGIN and END."""
    b = {name: best(runs) for name, runs in timings.items()}
    lines = _facts(args, argv, final["master-gauss-seidel"].steps) + _loops(timings, final, b) + _breakdown(b)
    lines += ["", "Final-state checks:", ""]
    lines += [f"- {c.line()}" for c in checks(final)]
    lines += ["", METHOD, END]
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
