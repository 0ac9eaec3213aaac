"""The console a newcomer sees: run-campaign prints one line per campaign with the time so far,
the run table only under -v with units in its headers and NaN explained, --dry-run the state of
each run, -q only the result; simulate says where its series went. Real campaigns, in process."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from windquad_cosim.cli.main import main
from windquad_cosim.paths import project_root

LINE = project_root() / "experiments" / "straight_line.toml"


def windquad(*args) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, [str(a) for a in args], prog_name="windquad")
    return result.exit_code, result.stdout, result.stderr


def experiment(tmp_path: Path, name: str, gains: list[float]) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'extends = "{LINE}"\n[campaign]\nname = "{name}"\n[master]\nstop_time = 1.0\n'
                    f'[design]\nmethod = "grid"\n[design.values]\n"controller.K_s_x" = {gains}\n')
    return path


@pytest.mark.slow
def test_run_campaign_prints_a_line_per_campaign_and_the_table_only_with_v(tmp_path, built_fmus):
    a, b = experiment(tmp_path, "first", [0.0, 1.0]), experiment(tmp_path, "second", [0.0, 1.0, 2.0])
    code, out, _ = windquad("run-campaign", a, b, "-o", tmp_path / "res", "-j", 1, "--no-report")
    assert code == 0, out
    lines = out.strip().splitlines()
    assert len(lines) == 2, out
    assert lines[0].startswith("[1/2] first: 2 runs, ") and "so far" in lines[0]
    assert lines[1].startswith("[2/2] second: 3 runs, ")
    code, out, _ = windquad("run-campaign", a, b, "-o", tmp_path / "res", "--no-report")
    assert out.strip().splitlines()[0].startswith("[1/2] first: 2 done already;")
    code, out, _ = windquad("run-campaign", b, "-o", tmp_path / "res", "--no-report", "-v")
    assert "rms_pos_error [m]" in out and "controller.K_s_x [m/s]" in out
    assert "nan: not measured" in out  # 1 s runs are shorter than the transient: max_pos_error_ss is NaN
    code, out, _ = windquad("run-campaign", b, "-o", tmp_path / "res", "--no-report", "-q")
    assert out.strip() == "second: 3 done already; " + out.strip().split("; ", 1)[1]


@pytest.mark.slow
def test_a_dry_run_lists_each_runs_state_and_changes_nothing(tmp_path, built_fmus):
    a = experiment(tmp_path, "first", [0.0, 1.0])
    assert windquad("run-campaign", a, "-o", tmp_path / "res", "-j", 1, "--no-report")[0] == 0
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "res").rglob("*"))
    b = experiment(tmp_path, "first", [1.0, 2.0])
    code, out, _ = windquad("run-campaign", b, "-o", tmp_path / "res", "--dry-run")
    assert code == 0
    assert "first: 2 runs in" in out and "1 done, 1 to run, 1 stale" in out
    assert [line.split()[2] for line in out.splitlines()[2:4]] == ["done", "to"]
    assert "  stale " in out
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "res").rglob("*")) == before


@pytest.mark.slow
def test_run_campaign_takes_the_master_options_of_simulate(tmp_path, built_fmus):
    a = experiment(tmp_path, "first", [0.0])
    code, out, err = windquad("run-campaign", a, "-o", tmp_path / "res", "-j", 1, "--no-report", "--stop-time", 2,
                              "--step", 0.005, "--algorithm", "jacobi", "--extrapolation", "linear")
    assert code == 0, out + err
    import pandas as pd
    runs = pd.read_parquet(tmp_path / "res" / "first" / "runs.parquet")
    assert runs[["master.stop_time", "master.step", "master.algorithm", "master.extrapolation"]].iloc[0].tolist() \
        == [2.0, 0.005, "jacobi", "linear"]


@pytest.mark.parametrize("out", [None, "s.parquet"])
def test_simulate_says_where_its_series_went_or_that_they_were_not_written(tmp_path, built_fmus, out):
    args = ["simulate", LINE, "--stop-time", 1] + (["-o", tmp_path / out] if out else [])
    code, text, _ = windquad(*args)
    assert code == 0
    if out:
        assert f"series: {tmp_path / out} (" in text and (tmp_path / out).is_file()
    else:
        assert "series: not written" in text and "-o FILE writes them" in text


def test_export_ssp_writes_beside_the_caller_without_o(tmp_path, built_fmus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, _ = windquad("export-ssp", LINE, "--step", 0.005)
    assert code == 0 and (tmp_path / "straight_line.ssp").is_file()
    assert out.startswith("straight_line.ssp: 4 components") and "step 0.005 s" in out


def test_every_command_takes_q_and_v():
    for name, command in main.commands.items():
        opts = {o for p in command.params for o in getattr(p, "opts", [])}
        assert {"-q", "--quiet", "-v", "--verbose"} <= opts, name
        if any(o == "--out" for o in opts):
            assert "-o" in opts, f"{name}: --out without -o"


@pytest.mark.parametrize("method, samples", [("sobol", 3), ("saltelli", 6)])
def test_a_sample_count_that_is_no_power_of_two_prints_no_library_warning(tmp_path, built_fmus, method, samples):
    """scipy's and SALib's notes on the balance of a Sobol' sequence are the docs' to say; the
    console printed scipy's with its source line."""
    from tests.support.cli_run import windquad as process

    pytest.importorskip("scipy", reason="sobol designs need scipy (the tune extra; the dev venv has it)")
    path = tmp_path / "s.toml"
    path.write_text(f'extends = "{LINE}"\n[campaign]\nname = "s"\n[design]\nmethod = "{method}"\n'
                    f'samples = {samples}\n[design.ranges]\n"controller.K_p_x" = [0.5, 2.0]\n'
                    '"controller.K_s_x" = [0.5, 2.0]\n')
    out = process("run-campaign", path, "-o", tmp_path / "res", "--dry-run")
    assert out.returncode == 0, out.stderr
    assert out.stderr == "" and "Warning" not in out.stdout
