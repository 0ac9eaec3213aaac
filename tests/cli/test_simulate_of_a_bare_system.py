"""`windquad simulate` of the smallest system a user writes for an FMU of their own: one
component, no [record]: the run is said as it was (simulated to the stop time), and that
nothing was recorded is said with how to record."""

from __future__ import annotations

from tests.support.cli_run import windquad
from windquad_cosim.paths import built_fmu


def test_a_system_that_records_nothing_says_so_and_the_time_it_simulated(tmp_path):
    path = tmp_path / "bare.toml"
    path.write_text(f'[components.w]\nfmu = "{built_fmu("wind")}"\n[master]\nstep = 0.5\nstop_time = 2.0\n')
    proc = windquad("simulate", path)
    assert proc.returncode == 0, proc.stderr
    assert "simulated 2 s in" in proc.stdout + proc.stderr
    assert f"note: {path} records nothing: it names no record.variables" in proc.stderr


def test_simulate_of_an_fmu_file_says_it_is_an_fmu_and_how_to_run_it():
    fmu = built_fmu("wind")
    proc = windquad("simulate", fmu)
    assert proc.returncode == 1
    assert f"{fmu} is an FMU, not a system: name it in a system TOML ([components.NAME] fmu = " in proc.stderr
    assert "codec" not in proc.stderr
