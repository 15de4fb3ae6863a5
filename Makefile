# Set-up and checks. `make demo` and `make test` are all a new machine needs (see README).
PYTHON ?= python3.12
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all test-random system-deps bench clean board

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install -e '.[test,embodiment,env]'
	$(BIN)/python -c "import cv2, lerobot, robosuite, h2r_bench"  # both opencv wheels write cv2/
	touch $(STAMP)

system-deps:
	bash scripts/system-deps.sh

demo: $(STAMP) system-deps
	$(BIN)/h2r-bench run --model copy-human --resume   # again: continues (re-evaluates) the same run

board: $(STAMP)  ## regenerate and verify what changed (make board FORCE=1: everything), then rebuild the board
	OMP_NUM_THREADS=1 $(BIN)/python -m h2r_bench.leaderboard.regenerate $(if $(FORCE),--force)

# File order: pytest-randomly (in the test extra) is switched off here; `make test-random` turns it on.
test: $(STAMP) system-deps
	$(BIN)/python -m pytest -p no:randomly -n 2 -m "not slow"

test-all: $(STAMP) system-deps
	$(BIN)/python -m pytest -p no:randomly -n 2

SEED ?=
test-random: $(STAMP) system-deps  ## the fast suite in a random order: make test-random [SEED=12345] (the seed is printed)
	$(BIN)/python -m pytest -p randomly -n 2 -m "not slow" $(if $(SEED),--randomly-seed=$(SEED))

clean:
	rm -rf $(VENV) .pytest_cache runs
