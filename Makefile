# windquad-cosim: `make help` lists the targets.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
FMU_DIR := build/fmus
WQ     := $(VENV)/bin/windquad
# the paper reproduction (experiments/*.toml), in the order their report reads them
CAMPAIGNS := paper_straight_line paper_sinusoid paper_baselines paper_sign_vs_tanh robustness_wind robustness_gust
# the full-vehicle study (study/vehicle.py, docs/vehicle.md section 6): its section of the same report;
# run without their own report.html (`windquad report results/<name>` writes one), for time;
# vehicle_controller_comparison (study/vehicle_controllers.py) flies every controller FMU, and
# controller_comparison (the kinematic one, V = 12 m/s) gives that section its kinematic column
VEHICLE_CAMPAIGNS := vehicle_trim vehicle_line vehicle_sinusoid vehicle_sign_vs_tanh vehicle_envelope \
                     vehicle_controller_comparison controller_comparison

# Every command and worker process imports numpy, pyarrow, pandas and matplotlib: with
# PYTHONDONTWRITEBYTECODE set (as some shells and images do), each would compile them again, seconds
# per process. The venv is the project's own, so its bytecode is cached in it.
unexport PYTHONDONTWRITEBYTECODE

.DEFAULT_GOAL := help
.PHONY: help venv venv-dev libtbb fmus kernel test test-fast lint docs run-campaign notebook accuracy \
        controller-benchmark tune-example sensitivity-example bench bench-publish clean

help: ## list the targets
	@grep -E '^[a-z%-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-14s %s\n", $$1, $$2}'

# uv installs the venv (seconds where pip takes minutes); it is fetched once into build/tools by the
# machine's own pip, outside the venv. The venv has no pip: `make extra-NAME` adds an extra.
UV       := build/tools/bin/uv
UV_PIP   := VIRTUAL_ENV=$(CURDIR)/$(VENV) $(UV) pip install
$(UV):
	@echo "fetching uv (the installer) into build/tools"
	@$(PYTHON) -m pip install --quiet --disable-pip-version-check --target build/tools uv
# uv's overrides that leave a requirement out: build/tools/no-cmake.txt, no-nbformat.txt
build/tools/no-%.txt:
	@mkdir -p build/tools && printf '%s\n' "$*; sys_platform == 'never'" > $@
LEAN := --override build/tools/no-cmake.txt --override build/tools/no-nbformat.txt

# Two stamps: the runtime (what make run-campaign needs) and, over it, the test and lint tools.
# The runtime leaves out two of fmpy's requirements that serve only fmpy commands windquad never runs:
# cmake (89 MB; compiling a source FMU's binary: fmubuild compiles with the C compiler) and nbformat
# (12 MB with jsonschema and jupyter_core; writing a simulation as a notebook). The dev extra brings
# them back (a test rebuilds FMUs with fmpy's cmake builder; nbclient needs nbformat).
$(VENV)/.runtime: pyproject.toml | $(UV) build/tools/no-cmake.txt build/tools/no-nbformat.txt
	@test -x $(PY) || { echo "creating the virtual environment $(VENV)"; $(UV) venv --quiet --python "$$(command -v $(PYTHON))" $(VENV); }
	@echo "installing windquad-cosim and its runtime dependencies into $(VENV)"
	@$(UV_PIP) $(LEAN) -e '.[run]'
	@touch $@

$(VENV)/.dev: $(VENV)/.runtime
	@echo "installing the test, lint and peer tools into $(VENV)"
	@$(UV_PIP) -e '.[dev]'
	@$(MAKE) --no-print-directory libtbb
	@touch $@

# an extra keeps the runtime lean, but for nbformat, which the notebook extra needs (nbclient)
extra-%: $(VENV)/.runtime ## add an extra of pyproject.toml to the venv: extra-tune, extra-dask, extra-notebook
	@$(PY) -c "import sys, tomllib; x = tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']; \
	  sys.exit(None if '$*' in x else 'make extra-$*: pyproject.toml has no extra named $*; its extras: ' + ', '.join(x))"
	@echo "installing the $* extra into $(VENV)"
	@$(UV_PIP) $(if $(filter notebook,$*),--override build/tools/no-cmake.txt,$(LEAN)) -e '.[$*]'

# ecospy's library links libtbb.so.12 (Debian: libtbb12). Installed when missing and the
# machine allows it (root with apt-get); never fails: without it the ecos tests skip, saying why.
libtbb:
	@if ldconfig -p 2>/dev/null | grep -q 'libtbb\.so\.12'; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  (apt-get install -y -qq libtbb12 >/dev/null 2>&1 || \
	   (apt-get update -qq >/dev/null 2>&1 && apt-get install -y -qq libtbb12 >/dev/null 2>&1)) \
	  || echo "libtbb12 could not be installed: the ecos tests will be skipped"; \
	else echo "libtbb12 is missing (apt-get install libtbb12 as root): the ecos tests will be skipped"; fi

venv: $(VENV)/.runtime ## create the virtual environment with what running needs (no test tools)

venv-dev: $(VENV)/.dev ## add the test, lint and peer tools to the virtual environment

# quiet when everything is up to date; otherwise one line per FMU it built
fmus: venv ## compile every model in fmus/ for FMI 2.0 and 3.0 into build/fmus (and the master's native kernel)
	@$(PY) -m windquad_cosim.fmubuild --out $(FMU_DIR)
	@$(MAKE) --no-print-directory kernel

kernel: venv ## compile the master's native stepping loop into build/kernel (else it is built on first use)
	@$(PY) -m windquad_cosim.master.kernel

# pytest-xdist spreads the tests over every core (-n auto); `make test` is lint, the fast set and the
# slow set as three steps, so a failure says which (.ci/run runs it)
# --dist loadgroup: the tests of one xdist_group share a worker (the examples run once: tests/cli/test_examples.py)
PYTEST := $(PY) -m pytest -n auto --dist loadgroup

test: venv-dev fmus ## lint, then the fast tests, then the slow ones (the whole suite)
	@echo "== lint =="
	@$(MAKE) --no-print-directory lint
	@echo "== fast tests (not marked slow) =="
	$(PYTEST) -m "not slow"
	@echo "== slow tests =="
	$(PYTEST) -m slow

test-fast: venv-dev fmus ## the tests not marked slow
	$(PYTEST) -m "not slow"

lint: venv-dev ## ruff and the import contracts
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/lint-imports

docs: venv ## write the generated documents again: docs/cli.md (from the commands), docs/architecture.md (docstrings)
	@$(PY) -m windquad_cosim.cli.docgen

# every campaign in one invocation: a line per campaign ([k/n] name: N runs, T s) with the time so far
# and an estimate of what is left; then the reports, the accuracy study and the reproduction
RUN_ALL  := $(CAMPAIGNS) $(VEHICLE_CAMPAIGNS) flight_conditions step_size_study
REPORTED := $(CAMPAIGNS) step_size_study

run-campaign: fmus ## run the paper reproduction and full-vehicle campaigns and the step-size study; writes results/reproduction.html
	@echo "== $(words $(RUN_ALL)) campaigns (about 2 minutes on two cores the first time; a line per campaign) =="
	@$(WQ) run-campaign $(RUN_ALL:%=experiments/%.toml) --no-report
	@echo "== the reports of $(words $(REPORTED)) campaigns (up to a minute when they are drawn again) =="
	@$(MAKE) --no-print-directory -j $(REPORT_JOBS) $(REPORTED:%=report-%)
	@echo "== the accuracy study and the reproduction =="
	@$(WQ) accuracy results/step_size_study
	@echo "== the controller benchmark, short form (every controller over the paper's scenarios, 3 seeds) =="
	@$(WQ) benchmark experiments/controller_benchmark.toml --short
	@$(WQ) reproduce results
	@echo "open results/reproduction.html"

# one campaign's report (make run-campaign draws REPORT_JOBS of them at a time: each is a process of its own)
REPORT_JOBS ?= 2
report-%: venv
	@$(WQ) report results/$*

notebook: venv extra-notebook ## run examples/analysis.ipynb on results/controller_comparison into results/analysis.ipynb
	@echo "running examples/analysis.ipynb on results/controller_comparison"
	@WINDQUAD_RESULTS=$(CURDIR)/results/controller_comparison $(PY) -c "import nbclient, nbformat; \
	nb = nbformat.read('examples/analysis.ipynb', 4); \
	nbclient.NotebookClient(nb, resources={'metadata': {'path': 'examples'}}).execute(); \
	nbformat.write(nb, 'results/analysis.ipynb')"
	@echo "wrote results/analysis.ipynb"

controller-benchmark: fmus ## every controller over the paper's scenarios, both plants, 10 Dryden seeds; writes results/controller_benchmark/benchmark.html
	$(WQ) benchmark experiments/controller_benchmark.toml

tune-example: fmus extra-tune ## tune the paper controller's gains for the worst case over the robustness envelope (docs/tune.md)
	$(WQ) tune experiments/tune_paper_gains.toml

sensitivity-example: fmus extra-tune ## which of wind, gains, phi and eps drive the tracking error (docs/sensitivity.md)
	$(WQ) run-campaign experiments/sensitivity_robustness.toml --no-report
	$(WQ) sensitivity results/sensitivity_robustness
	$(WQ) run-campaign experiments/sensitivity_vehicle.toml --no-report
	$(WQ) sensitivity results/sensitivity_vehicle

accuracy: fmus ## the step-size study: co-simulation error against the monolithic reference, observed order
	$(WQ) run-campaign experiments/step_size_study.toml
	$(WQ) accuracy results/step_size_study

bench: fmus ## measure the master against plain fmpy and libcosim; writes results/bench/BENCHMARKS.md
	$(PY) -m windquad_cosim.bench

bench-publish: fmus ## the same, and update the tracked BENCHMARKS.md with the figures
	$(PY) -m windquad_cosim.bench --out BENCHMARKS.md

clean: ## remove builds and the installer (the venv stays)
	rm -rf build
