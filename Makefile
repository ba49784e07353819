# Set-up and everyday tasks. `make train` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
TORCH  := torch==2.13.0
STAMP  := $(VENV)/.installed
ARGS   ?=

.PHONY: install train test test-fast lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet "$(TORCH)"
	$(BIN)/pip install --quiet -e ".[all,dev]" "$(TORCH)"
	touch $(STAMP)

install: $(STAMP)

## The main job: HDDPG on scenario 1 (the improved configuration) against its own embedded sim
## bridge (an in-process Zenoh peer link, no router), then its deterministic evaluation.
## Run again, it continues (or, when finished, only re-evaluates) the run in runs/hddpg_s1.
train: $(STAMP)
	if [ -f runs/hddpg_s1/config.yaml ]; then $(BIN)/hddpg train --resume runs/hddpg_s1 $(ARGS); \
	else $(BIN)/hddpg train --algo hddpg --scenario 1 --config trainer/configs/improved.yaml --seed 1 \
		--out runs/hddpg_s1 $(ARGS); fi
	$(BIN)/hddpg evaluate --checkpoint runs/hddpg_s1/trial_0/checkpoint.pt --episodes 100 --seed 1

## The whole test suite.
test: $(STAMP)
	$(BIN)/python -m pytest $(ARGS)

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow" $(ARGS)

lint: $(STAMP)
	$(BIN)/ruff check hddpg sim_bridge trainer export policy_server deploy benches tests

bench: $(STAMP)
	$(BIN)/hddpg bench sim --json

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
