# activeface — every target sets up what it needs.
#   make dataset                      # small default sweep (configs/default.toml)
#   make dataset CONFIG=configs/smoke.toml OUT=/tmp/data WORKERS=2
#   make test                         # the whole suite (slow end-to-end tests included)

SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
CONFIG ?= configs/default.toml
OUT ?= data
WORKERS ?=
CACHE ?= .cache
DATA ?= $(OUT)/default/latest
METHOD ?=
SPEC ?=
export MUJOCO_GL ?= egl
export OMP_WAIT_POLICY ?= PASSIVE
export PYTHONUNBUFFERED := 1

GL_PACKAGES := libegl1 libopengl0 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6
# headless Chromium and its driver: the viewer's browser test (tests/test_viewer_browser.py)
BROWSER_PACKAGES := chromium chromium-driver
# pip -qq: pip 26 shows its build backend's notices at -q (setuptools' "Editable installation." on every set-up) and
# this machine's index config warnings; -qq shows errors only
PIP_QUIET := -qq
SETUP_STAMP := $(VENV)/.setup-done
DEV_STAMP := $(VENV)/.setup-dev-done
ASSETS_STAMP := $(CACHE)/objects/catalog.json

SCENARIO ?=
VERSION ?=
ENGINE ?=
CHECKPOINT ?= runs/ec-efficientnet_b0-depth/best.pt
EPISODES ?=
MEDIA ?=
STEPS ?=
LABELS ?= ec
EPOCHS ?=
MAX_STEPS ?=
A ?=
B ?=
BASELINE ?=
DIST ?= dist
RUNS ?= runs
RECIPE ?=
EPOCHS_OVERRIDE ?=
REPLAY_CHECKPOINT ?=
PUSH ?=
RESEARCH_ONLY ?=

.PHONY: setup setup-dev assets dataset labels labels-check card verify versions diff publish train experiments trials eval replay policy rl test test-fast bench clean help

help:
	@echo "make setup | setup-dev | assets | dataset [CONFIG= OUT= WORKERS=] | labels [METHOD=all|ds|ir|ss|ec|plan SPEC= DATA=] | labels-check | card | verify | versions | diff A= B= | publish [PUSH=org/name] | train [LABELS=ec EPOCHS= MAX_STEPS=] | experiments | eval [CHECKPOINT= EPISODES= STEPS= SCENARIO= MEDIA= RERUN=] | replay [DATA= REPLAY_CHECKPOINT= MEDIA= RERUN=] | trials [DATA= RUNS= STAGE=] | policy [OUT= RUNS= RECIPE=trial|memory|cpu|thesis] | rl [RL=memory|finetune|ppo DATA= RL_CHECKPOINT=] | test | test-fast | bench | clean"

setup: $(SETUP_STAMP)

# what every job needs: the GL packages and the pinned dependencies (make dataset sets up no more). pip byte-compiles
# its ~17,000 files on one core; compileall does it on every core (bytecode matters: with PYTHONDONTWRITEBYTECODE set,
# an uncompiled venv recompiles torch in every process, +7 s each; a few files written for newer Pythons fail, as in pip).
# anny's first model build (~100 s, mostly one core) runs beside the byte-compilation (~30 s on both cores).
$(SETUP_STAMP): pyproject.toml scripts/setup_system.sh
	bash scripts/setup_system.sh $(GL_PACKAGES)
	test -x $(PY) || python3.11 -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install $(PIP_QUIET) --upgrade pip
	$(PY) -m pip install $(PIP_QUIET) --no-compile -e .
	$(PY) -c "import mujoco, dlib, webdataset, pyarrow, torch, torchvision, datasets, anny; print('setup ok: mujoco', mujoco.__version__, '| torch', torch.__version__, '| anny', anny.__version__)"
	$(PY) -m pipelines.humans_cli --warm & warm=$$!; \
	$(PY) -m compileall -q -j 0 $(VENV)/lib > /dev/null || true; \
	wait $$warm
	touch $@

# and what the tests and the extras need: pytest, Ray, stable-baselines3, headless Chromium (make test, bench, ENGINE=ray)
setup-dev: $(DEV_STAMP)

$(DEV_STAMP): $(SETUP_STAMP)
	bash scripts/setup_system.sh $(BROWSER_PACKAGES)
	$(PY) -m pip install $(PIP_QUIET) --no-compile -e '.[dev,ray,rl]'
	$(PY) -m compileall -q -j 0 $(VENV)/lib > /dev/null || true
	$(PY) -c "import pytest, xdist, ray, stable_baselines3, selenium; print('setup-dev ok: pytest', pytest.__version__, '| ray', ray.__version__)"
	touch $@

assets: setup $(ASSETS_STAMP)

$(ASSETS_STAMP):
	$(PY) -m pipelines.make_assets --out $(CACHE)/objects

dataset: setup assets $(if $(filter ray,$(ENGINE)),setup-dev)
	$(PY) -m pipelines.cli --config $(CONFIG) --out $(OUT) $(if $(WORKERS),--workers $(WORKERS)) $(if $(SCENARIO),--set scene.scenario=$(SCENARIO)) $(if $(VERSION),--set 'dataset.version="$(VERSION)"') $(if $(ENGINE),--engine $(ENGINE))

# labels, then the card (if the version has one): it shows label statistics
labels: setup
	$(PY) -m labelers.cli --data $(DATA) $(if $(METHOD),--method $(METHOD)) $(if $(SPEC),--spec $(SPEC))
	if [ -f $(DATA)/README.md ]; then $(PY) -m datacards.cli card --data $(DATA) --no-figures; fi

labels-check: setup
	$(PY) -m labelers.cli --data $(DATA) --check $(if $(SPEC),--spec $(SPEC))

card: setup
	$(PY) -m datacards.cli card --data $(DATA)

verify: setup
	$(PY) -m datacards.cli verify --data $(DATA)

versions: setup
	$(PY) -m datacards.cli versions --root $(OUT)

diff: setup
	@test -n "$(A)" -a -n "$(B)" || { echo "usage: make diff A=<version dir> B=<version dir>"; exit 2; }
	$(PY) -m datacards.cli diff $(A) $(B)

publish: setup
	$(PY) -m datacards.cli publish --data $(DATA) --dist $(DIST) $(if $(PUSH),--push $(PUSH)) $(if $(RESEARCH_ONLY),--research-only)

train: setup
	$(PY) -m training.train --labels $(LABELS) --data $(DATA) $(if $(EPOCHS),--epochs $(EPOCHS)) $(if $(MAX_STEPS),--max-steps $(MAX_STEPS))

experiments: setup
	$(PY) -m training.experiments --data $(DATA) $(if $(MAX_STEPS),--max-steps $(MAX_STEPS))

# issue 31's trial matrix (activeface-trial: cached RGB-D crops, exact move targets, minutes per trial), then STAGE=live
trials: setup
	bash scripts/trials.sh PY=$(PY) DATA=$(DATA) RUNS=$(RUNS)/trials $(if $(STAGE),STAGE=$(STAGE))

eval: setup
	$(PY) -m training.evaluate --checkpoint $(CHECKPOINT) $(if $(EPISODES),--episodes $(EPISODES)) $(if $(STEPS),--steps $(STEPS)) $(if $(SCENARIO),--scenario $(SCENARIO)) $(if $(WORKERS),--workers $(WORKERS)) $(if $(MEDIA),--media $(MEDIA)) $(if $(RERUN),--rerun $(RERUN))

# offline replay on the recorded val grids: baselines, label columns, parallax (+ model with CHECKPOINT=)
replay: setup
	$(PY) -m training.replay --data $(DATA) $(if $(STEPS),--steps $(STEPS)) $(if $(REPLAY_CHECKPOINT),--checkpoint $(REPLAY_CHECKPOINT)) $(if $(MEDIA),--media $(MEDIA)) $(if $(RERUN),--rerun $(RERUN))

# sweep configs/policy.toml if missing -> trial net (RGB-D + cell features, exact moves; RECIPE=memory: then the memory actor on the grids; RECIPE=cpu|thesis: labels -> HydraNet) -> replay -> live eval, into $(RUNS)/policy
policy: setup assets
	$(PY) -m training.recipe --out $(OUT) --runs $(RUNS) $(if $(RECIPE),--recipe $(RECIPE)) $(if $(EPOCHS_OVERRIDE),--epochs $(EPOCHS_OVERRIDE))

# RL on the recorded grids (training/rl): RL=memory|finetune|ppo on DATA, starting from the policy's trial.pt (not ppo)
RL ?= memory
rl: setup
	$(PY) -m training.rl.cli $(RL) --data $(DATA) $(if $(filter-out ppo,$(RL)),--checkpoint $(or $(RL_CHECKPOINT),$(RUNS)/policy/trial.pt)) --out $(RUNS)/rl-$(RL)

# two test processes (pytest-xdist) on the 2 cores: the Ray tests share one (xdist_group "ray"); TEST_PROCS=0 runs in this one
TEST_PROCS ?= 2
test: setup-dev assets
	$(PY) -m pytest -q $(if $(filter-out 0,$(TEST_PROCS)),-n $(TEST_PROCS) --dist loadgroup)

test-fast: setup-dev
	$(PY) -m pytest -q -m "not slow"

bench: setup-dev assets
	$(PY) -m benchmarks.labels
	$(PY) -m benchmarks.train --data $(DATA)
	$(PY) -m benchmarks.views --data $(DATA)
	$(PY) -m benchmarks.replay $(if $(wildcard $(DATA)/labels.parquet),--data $(DATA))
	$(PY) -m benchmarks.grid_env --data $(DATA)
	$(PY) -m benchmarks.window
	$(PY) -m benchmarks.stages
	$(PY) -m benchmarks.depth_png
	$(PY) -m benchmarks.sweep $(if $(BASELINE),--baseline $(BASELINE))
	$(PY) -m benchmarks.sweep_changes
	$(PY) -m benchmarks.memory
	$(PY) -m benchmarks.cli
	$(PY) -m benchmarks.analytics --data $(DATA)
	$(PY) -m benchmarks.images --data $(DATA)
	$(PY) -m benchmarks.humans
	$(PY) -m benchmarks.media --data $(DATA)

clean:
	rm -rf $(VENV) .pytest_cache
