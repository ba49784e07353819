# Set-up and everyday tasks. `make train` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
TORCH  := torch==2.13.0
STAMP  := $(VENV)/.installed
ARGS   ?=
WORKERS ?= auto

.PHONY: install train test test-fast lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet "$(TORCH)"
	$(BIN)/pip install --quiet -e ".[all,dev]" "$(TORCH)"
	touch $(STAMP)

install: $(STAMP)

## The main job: the S1 recipe (trainer/recipes/s1.yaml, models/hddpg_s1: HDDPG on scenario 1
## with the improved configuration) against its own embedded sim bridge (a Zenoh peer link on
## loopback, no router), then the deterministic evaluation of the checkpoint the recipe chose
## (best.pt). Run again, it continues (or, when finished, only re-evaluates) runs/hddpg_s1.
train: $(STAMP)
	if [ -f runs/hddpg_s1/recipe.yaml ]; then $(BIN)/hddpg train --resume runs/hddpg_s1 $(ARGS); \
	else $(BIN)/hddpg train --recipe s1 --out runs/hddpg_s1 $(ARGS); fi
	$(BIN)/hddpg evaluate --checkpoint runs/hddpg_s1/s1/trial_0/best.pt --episodes 100 --seed 1

## The whole test suite, one worker per core (each test file on one worker: its module fixtures
## start once; every test has ports of its own, so the workers never meet).
test: $(STAMP)
	$(BIN)/python -m pytest -n $(WORKERS) --dist loadfile $(ARGS)

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n $(WORKERS) --dist loadfile -m "not slow" $(ARGS)

lint: $(STAMP)
	$(BIN)/ruff check hddpg sim_bridge trainer export policy_server deploy benches tests

bench: $(STAMP)
	$(BIN)/hddpg bench sim --json

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
