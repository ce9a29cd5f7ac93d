# hpo-rs: every target does its own set-up (`make install` is idempotent).
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
# The CPU wheel on this kind of machine (SB3 needs torch; SBX trains with JAX).
TORCH_SPEC ?= torch==2.13.0
# Optional dependency groups; on a GPU machine add cuda: make install EXTRAS=brax,robosuite,wandb,dev,cuda
EXTRAS ?= brax,robosuite,wandb,optuna,dev
comma := ,
STAMP := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))
PYTEST_ARGS ?=
# The campaign's output folder; when it is absent, the study's published data (if present).
RESULTS ?= outputs/campaign
REFERENCE ?= ../shared/reference
GROUPING ?= run
TABLES ?= tables
FIGURES ?= figures

.DEFAULT_GOAL := help
.PHONY: help install demo demo-sbx demo-lunarlander bench-demo test test-fast test-sweeper-alone published-data lint type format bench bench-dehb bench-vector bench-paper-best mutation-check check-upstream tables figures report clean results campaign campaign-smoke

help:  ## List targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "%-12s %s\n",$$1,$$2}'

$(STAMP): pyproject.toml requirements.lock
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade 'pip>=24'
	$(PY) -m pip install --quiet '$(TORCH_SPEC)'
	$(PY) -m pip install --quiet -c requirements.lock -e '.[$(EXTRAS)]' \
		--config-settings editable_mode=compat
	# compat mode puts only the repo root on sys.path; the hydra_plugins namespace package
	# lives under launchers/, so add that root too (keeps plugin discovery in subprocesses).
	echo "$(CURDIR)/launchers" > "$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/hpo_rs_launchers.pth"
	touch $@

install: $(STAMP)  ## Create .venv with the pinned dependency set (idempotent)

DEMO_SEED ?= 5
demo: install  ## The main job: DEHB shapes MountainCar-v0 (rejax PPO, energy term) against its baseline; verdict, figure, policy (~1 min)
	$(PY) -m launchers.demo --seed $(DEMO_SEED)

demo-sbx: install  ## The main job's sweep through SBX, one process a training (~6 min)
	$(PY) -m launchers.demo --env mountaincar-sbx --seed $(DEMO_SEED)

demo-lunarlander: install  ## The previous demo: a DEHB sweep of LunarLander PPO (smoke budget) against its baseline
	$(PY) -m launchers.demo --env lunarlander

bench-demo: install  ## The main demo on seeds 1-5: better beyond 2 standard errors on >= 3, worse on none (~10 min)
	$(PY) tests/benchmarks/demo.py $(BENCH_DEMO_ARGS)

CAMPAIGN ?= smoke
campaign: install  ## The experiment campaign CAMPAIGN (conf/campaign/<name>.yaml) into RESULTS; resumable
	$(PY) -m launchers.campaign --preset $(CAMPAIGN) --out $(RESULTS) $(CAMPAIGN_ARGS)

campaign-smoke: install  ## The miniature campaign, then its tables and figures (about 15 min on 2 cores)
	$(PY) -m launchers.campaign --preset smoke --out outputs/campaign-smoke
	$(MAKE) tables figures RESULTS=outputs/campaign-smoke TABLES=outputs/campaign-smoke/tables FIGURES=outputs/campaign-smoke/figures

# The sweeper as its own distribution (launchers/pyproject.toml) in a venv with nothing else:
# its tests prove it needs neither hpo-rs nor the RL stack. `pytest` (not `python -m pytest`)
# keeps the work tree off sys.path, so only the installed copy can be imported.
SWEEPER_VENV ?= .cache/sweeper-venv
SWEEPER_STAMP := $(SWEEPER_VENV)/.installed
# a copy, not editable: reinstalled whenever a plugin source changes (new modules included)
$(SWEEPER_STAMP): launchers/pyproject.toml requirements.lock $(shell find launchers/hydra_plugins -name '*.py')
	rm -rf $(SWEEPER_VENV) launchers/build  # a stale build/ would ship deleted modules
	python3 -m venv $(SWEEPER_VENV)
	$(SWEEPER_VENV)/bin/python -m pip install --quiet --upgrade 'pip>=24'
	$(SWEEPER_VENV)/bin/python -m pip install --quiet -c requirements.lock ./launchers pytest
	rm -rf launchers/build launchers/*.egg-info  # setuptools' in-tree leftovers
	touch $@

SWEEPER_PYTEST = ../$(SWEEPER_VENV)/bin/pytest plugin -c ../pyproject.toml --rootdir .. -rs -p no:cacheprovider $(PYTEST_ARGS)
test-sweeper-alone: $(SWEEPER_STAMP)  ## The sweeper plugin's tests in a bare venv with only hydra-hpo-rs-sweeper installed
	cd tests && $(SWEEPER_PYTEST)

# The sweeper's own tests (tests/plugin) run once, where they prove the most: in the bare venv
# of `test-sweeper-alone`, which holds the plugin and nothing of hpo-rs. They run beside the
# main suite: they mostly wait on job processes while the main suite's trainings keep both
# cores busy, so the main suite runs niced and the sweeper's timing-bound fault tests get the
# CPU when they ask. The sweeper's output is printed whole once both suites have ended; either
# failing fails the target, and an interrupt stops both.
# The main suite runs on TEST_WORKERS pytest-xdist workers: most of its time is one process
# compiling XLA or waiting on a training's subprocess, so one worker left a core idle for the
# half hour after the sweeper's suite ends. The `slurm` tests share one worker (their
# xdist_group): the one-node cluster runs one test's jobs at a time.
TEST_WORKERS ?= 2
test: install lint type $(SWEEPER_STAMP)  ## Lint, type-check and run every CPU test (the sweeper's in its bare venv, alongside)
	@log=$$(mktemp); \
	(cd tests && exec $(SWEEPER_PYTEST)) >"$$log" 2>&1 & sweeper=$$!; \
	trap 'kill $$sweeper 2>/dev/null; rm -f "$$log"; exit 130' INT TERM HUP; \
	nice -n 10 $(PY) -m pytest -m "not gpu" -rs --ignore=tests/plugin \
		-n $(TEST_WORKERS) --dist loadgroup $(PYTEST_ARGS); main=$$?; \
	wait $$sweeper; alone=$$?; \
	echo "==== the sweeper's tests in its bare venv (make test-sweeper-alone), run alongside ===="; \
	cat "$$log"; rm -f "$$log"; \
	echo "main suite: exit $$main; the sweeper alone: exit $$alone"; \
	[ $$main -eq 0 ] && [ $$alone -eq 0 ]

test-fast: install  ## Tests without the slow tier (real trainings, subprocesses)
	$(PY) -m pytest -m "not slow and not gpu" -rs $(PYTEST_ARGS)

lint: install  ## ruff check and format check
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: install  ## Auto-format and auto-fix
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

type: install  ## mypy (strict) on hpo_rs, analysis, launchers; the sweeper plugin from its own folder
	$(VENV)/bin/mypy
	cd launchers && $(CURDIR)/$(VENV)/bin/mypy

PUBLISHED ?= .cache/published
PUBLISHED_URL ?=
published-data: install  ## Download the study's published results (pinned commit, SHA-256 checked) into PUBLISHED
	$(PY) -m analysis published --out $(PUBLISHED) $(if $(PUBLISHED_URL),--url $(PUBLISHED_URL))

results:
	@if [ -e "$(RESULTS)" ]; then echo "$(RESULTS)" > .results; \
	elif [ -f "$(PUBLISHED)/optimisation_experiments/optimisation_evaluation_results.csv" ]; then \
	  echo "$(RESULTS) not found: using the published data in $(PUBLISHED)" >&2; echo "$(PUBLISHED)" > .results; \
	elif [ -d "$(REFERENCE)" ]; then echo "$(RESULTS) not found: using the study's published data in $(REFERENCE)" >&2; \
	  echo "$(REFERENCE)" > .results; \
	else echo "no results: run a campaign, \`make published-data\`, or set RESULTS=path/to/evaluations.csv" >&2; exit 1; fi

tables: install results  ## Paper tables from RESULTS into tables/ (GROUPING=run|paper)
	$(PY) -m analysis tables --input "$$(cat .results)" --out $(TABLES) --grouping $(GROUPING)

figures: install results  ## Paper figures from RESULTS into figures/
	$(PY) -m analysis figures --input "$$(cat .results)" --out $(FIGURES)

report: tables figures  ## report.md and a self-contained report.html: provenance, tables, figures, captions, data quirks
	$(PY) -m analysis report --input $(TABLES) --figures $(FIGURES) --out report.md

bench: install  ## Benchmarks: ratios measured side by side in one run
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/run.py $(BENCH_ARGS)
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/sweeper.py
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/campaign.py
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/wipe.py
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/brax_adapter.py
	$(MAKE) bench-dehb

bench-vector: install  ## SBX vs rejax: trainings per second (packs of 1/3/8/24), then the demo's whole sweep on seeds 1-5 (~45 min)
	$(PY) tests/benchmarks/vector.py $(BENCH_VECTOR_ARGS)
	MPLBACKEND=Agg JAX_PLATFORMS=cpu $(PY) tests/benchmarks/vector_sweep.py $(BENCH_VECTOR_SWEEP_ARGS)

bench-dehb: install  ## DEHB quality: ours vs dehb 0.1.2 vs random search, 8 problems, 100 seeds (~6 min; exits 1 on a failed criterion)
	$(PY) tests/benchmarks/dehb_compare.py $(BENCH_DEHB_ARGS)

check-upstream: install  ## Network check: has an upstream limit behind a forced pin lifted? (exit 1 if so)
	$(PY) .ci/check_upstream.py

mutation-check: install  ## mutmut over the core in a copy of the tree: baseline, score per module, survivors (hours; MUTATION_ARGS="--modules F" for part)
	$(PY) tests/mutation_check.py $(MUTATION_ARGS)

bench-paper-best: install  ## LunarLander PPO: the paper's best configuration vs the baseline, 3 seeds each, full budget, as run (~12 min)
	JAX_PLATFORMS=cpu $(PY) tests/benchmarks/paper_best.py $(BENCH_ARGS)

clean:  ## Remove caches and run outputs (keeps .venv)
	rm -rf .pytest_cache .mypy_cache .ruff_cache outputs multirun .results
