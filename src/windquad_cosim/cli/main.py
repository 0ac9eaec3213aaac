"""The `windquad` group: its options, the exit codes, and the one place where every
command is registered. The commands live one per module next to this one."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import click

from ..errors import WindquadError
from . import verbosity
from .accuracy import accuracy
from .benchmark import benchmark_cmd
from .campaign import run_campaign_cmd
from .columns import columns
from .compare import compare
from .exitcodes import ExitCode, PackageError, file_system_message
from .export import export
from .interface import check_interface_cmd
from .plot import plot
from .report import report
from .reproduce import reproduce
from .rerun import rerun
from .sensitivity import sensitivity
from .simulate import simulate
from .ssp import export_ssp
from .table import table_fmu
from .tune import tune

PROJECT_ENV = "WINDQUAD_PROJECT"  # windquad_cosim.paths reads it


class WindquadGroup(click.Group):
    """A group that turns the package's errors into exit codes, once for every command."""

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        """Every command gets -q/--quiet and -v/--verbose (cli/verbosity.py), the same on each."""
        cmd.params.extend(verbosity.options())
        super().add_command(cmd, name)

    def invoke(self, ctx: click.Context):
        previous = _terminate_as_exit()
        verbosity.reset()
        try:
            return super().invoke(ctx)
        except WindquadError as exc:
            # the package's own errors, and the file system's (below): anything else is a bug
            # and keeps its traceback
            raise PackageError(exc) from exc
        except ModuleNotFoundError as exc:
            extra = EXTRAS.get((exc.name or "").partition(".")[0])
            if extra is None:
                raise
            raise click.ClickException(
                f"windquad {ctx.invoked_subcommand} needs {exc.name}, from the '{extra}' extra, which is not "
                f"installed: `make extra-{extra}` in the repository (or pip install "
                f"'windquad-cosim[{extra}]')") from None
        except OSError as exc:  # an output that cannot be written, a full disk, a file that vanished
            raise PackageError(WindquadError(file_system_message(exc))) from exc
        except KeyboardInterrupt:  # Ctrl-C: the help's 130 (click's own would be "Aborted!" and 1)
            click.echo("\ninterrupted", err=True)
            raise click.exceptions.Exit(ExitCode.INTERRUPTED) from None
        finally:
            if previous is not None:  # a host process (a test's CliRunner) gets its own handler back
                signal.signal(signal.SIGTERM, previous)


# the optional dependencies a command may need (pyproject.toml [project.optional-dependencies])
EXTRAS = {"pandas": "study", "matplotlib": "study", "scipy": "tune", "pythonfmu": "python",
          "optuna": "tune", "cmaes": "tune", "SALib": "tune", "dask": "dask", "distributed": "dask"}


def _on_sigterm(signum, frame) -> None:
    raise SystemExit(ExitCode.TERMINATED)


def _terminate_as_exit():
    """SIGTERM ends a command as an exception does: its `finally` blocks and atexit handlers run,
    so its workers stop and its scratch folders (extracted FMUs and SSPs) are removed, as on
    Ctrl-C (SIGINT is Python's KeyboardInterrupt already). The main thread only (signal's rule),
    and only where nothing else handles SIGTERM; returns the handler to restore, or None."""
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None):
        return signal.signal(signal.SIGTERM, _on_sigterm)
    return None


@click.group(cls=WindquadGroup, context_settings=dict(help_option_names=["-h", "--help"], show_default=True))
@click.version_option(package_name="windquad-cosim")
@click.option("--project", type=click.Path(exists=True, file_okay=False, path_type=Path), envvar=PROJECT_ENV,
              show_envvar=True, help="The project folder: where fmus/, build/fmus/ and experiments/ are "
                                     "(default: the repository the package runs from).")
def main(project: Path | None) -> None:
    """Co-simulate a quadrotor under wind with separate FMUs and run parameter campaigns.

    \b
    Examples (<RUN_ID>, <RUN_A>, <RUN_B>: a run id, from runs.parquet or
    `windquad run-campaign EXPERIMENT --dry-run`):
      windquad simulate experiments/straight_line.toml -o straight.parquet
      windquad simulate experiments/paper_sinusoid.toml --point 2 --step 0.005 --algorithm jacobi
      windquad simulate experiments/straight_line.toml --set controller.K_p_x=2
      windquad run-campaign experiments/robustness_gust.toml --dry-run
      windquad run-campaign experiments/robustness_gust.toml -j 2 --run-timeout 60
      windquad report results/robustness_gust
      windquad columns results/robustness_gust
      windquad rerun results/robustness_gust <RUN_ID>
      windquad export results/robustness_gust --format csv --runs <RUN_ID>
      windquad plot results/robustness_gust --best rms_pos_error_ss --count 3
      windquad compare results/controller_comparison:<RUN_A> results/controller_comparison:<RUN_B>
      windquad accuracy results/step_size_study
      windquad sensitivity results/sensitivity_robustness --metric rms_pos_error_ss
      windquad tune experiments/tune_paper_gains.toml --trials 24
      windquad reproduce results
      windquad check-interface build/fmus/fmi2/controller_py.fmu --role controller
      windquad export-ssp experiments/straight_line.toml -o line.ssp
      windquad simulate line.ssp --algorithm jacobi
      windquad <COMMAND> -h      (the options of a command)

    \b
    Every command takes -q (only errors and the result) and -v (the detail:
    run tables, every note); every command that writes takes -o (--out;
    run-campaign: --out-dir, the folder of the campaigns).

    \b
    Exit codes:
      0    done
      1    failed: a run that did not complete (run-campaign: none of its
           runs completed), an FMU that does not fit its role, an invalid
           experiment or FMU, an FMU error, a damaged results folder, an
           output that cannot be written; one line 'Error: ...' names the
           file, component and variable
      2    usage: an unknown option or choice, a bad --set, a missing file
           or a folder that is not a campaign's results
      130  interrupted (Ctrl-C); run-campaign keeps the finished runs
      143  terminated (SIGTERM); scratch folders removed, finished runs kept
    """
    if project is not None:
        # set before any command runs: the layers below read it when they look for files
        os.environ[PROJECT_ENV] = str(project.resolve())


# The one registration point: every command of `windquad`.
for _command in (simulate, run_campaign_cmd, rerun, columns, report, accuracy, reproduce, check_interface_cmd,
                 export_ssp, table_fmu, export, plot, compare, benchmark_cmd, sensitivity, tune):
    main.add_command(_command)


def run() -> None:
    """The console script `windquad` (and `python -m windquad_cosim`)."""
    main(prog_name="windquad")
