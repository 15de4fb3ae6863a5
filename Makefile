# Set-up and checks. `make demo` and `make test` are all a new machine needs (see README).
PYTHON ?= python3.12
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all system-deps bench clean board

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

board: $(STAMP)  ## regenerate, verify and rebuild every committed leaderboard submission
	scripts/board_runs.sh

test: $(STAMP) system-deps
	$(BIN)/python -m pytest -n 2 -m "not slow"

test-all: $(STAMP) system-deps
	$(BIN)/python -m pytest -n 2

clean:
	rm -rf $(VENV) .pytest_cache runs
