"""The benchmark's loops compute the same thing (timing is not tested)."""

from __future__ import annotations

import pytest

from windquad_cosim.bench import agreement, peers, report, suite

MODELS = ("plant", "wind", "reference", "controller")


@pytest.fixture(scope="module")
def short_run(built_fmus):
    for model in MODELS:
        built_fmus[(model, "2.0")]
    timings, final = suite.measure(stop_time=0.2, step=1e-3, repeat=1, libcosim=peers.have_libcosim(),
                                   warmup=False)
    return timings, final


def test_master_and_naive_fmpy_loop_agree_exactly(short_run):
    timings, final = short_run
    gs, naive = final["master-gauss-seidel"], final["naive-fmpy"]
    assert gs.steps == naive.steps == 200
    assert gs.state["plant.x"] > 1.0  # the quadrotor has moved along the line
    # same operations in the same order: bit for bit
    assert naive.state == gs.state
    assert all(check.ok for check in agreement.checks(final)), [c.line() for c in agreement.checks(final)]


def test_libcosim_agrees_with_the_jacobi_master(short_run):
    pytest.importorskip("libcosimpy")
    timings, final = short_run
    lc, jac = final["libcosim+observer"], final["master-jacobi"]
    assert lc.steps == 199  # the first step is taken before the clock starts
    for name in ("plant.x", "plant.y"):
        assert lc.state[name] == pytest.approx(jac.state[name], abs=agreement.LIBCOSIM_ATOL)
    assert lc.state != final["master-gauss-seidel"].state  # Jacobi and Gauss-Seidel do differ


def test_the_section_is_replaced_in_place(tmp_path):
    out = tmp_path / "BENCHMARKS.md"
    out.write_text("# Benchmarks\n\n<!-- bench:other -->\nkeep\n<!-- /bench:other -->\n")
    for text in ("first", "second"):
        report.write_section(out, f"{report.BEGIN}\n{text}\n{report.END}\n")
    result = out.read_text()
    assert "keep" in result and "second" in result and "first" not in result
    assert result.count(report.BEGIN) == 1


@pytest.mark.slow
def test_campaign_bench_reuses_instances(built_fmus):
    from windquad_cosim.bench import campaign as bench_campaign

    for model in MODELS:
        built_fmus[(model, "2.0")]
    (row,) = bench_campaign.measure(workers=(1,), runs=4)
    assert row["runs"] == 4 and row["runs_per_s"] > 0
    # one worker: the first run loads the FMUs, the three others reset them
    assert row["loads"] == 1 and row["reset_setup_s"] < row["load_setup_s"]
    # the worker's CPU time is counted (it ended), and a run costs it more than the main process
    assert row["worker_cpu_s"] > row["main_cpu_s"] > 0 and row["worker_start_s"] > 0
    assert "| 1 |" in bench_campaign.section([row], "test")


@pytest.mark.slow
def test_the_scale_benchmark_writes_its_experiment_under_build_never_where_it_is_started(tmp_path):
    import subprocess
    import sys

    from windquad_cosim.bench.scale import default_folder
    from windquad_cosim.paths import project_root

    written = default_folder() / "scale_20.toml"
    written.unlink(missing_ok=True)
    subprocess.run([sys.executable, "-m", "windquad_cosim.bench.scale", "dry-run", "20"], cwd=tmp_path,
                   check=True, capture_output=True, text=True)
    assert list(tmp_path.iterdir()) == []
    assert written.is_file()
    assert default_folder().is_relative_to(project_root() / "build")
