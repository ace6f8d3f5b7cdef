# Two commands do all the set-up on a fresh machine:
#   make run    the paper's experiment on the simulated arm, both controllers, with figures
#   make test   lint, format check, type check and the whole test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
RUN_DIR ?= runs/paper
CONFIG ?= configs/arm.yaml

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11) and "Python >= 3.11 is needed")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	$(BIN)/vfc-hil simulate --config $(CONFIG) --controller inverse_dynamics --out $(RUN_DIR)/inverse_dynamics
	$(BIN)/vfc-hil simulate --config $(CONFIG) --controller two_loop --out $(RUN_DIR)/two_loop
	$(BIN)/vfc-hil report $(RUN_DIR)/inverse_dynamics $(RUN_DIR)/two_loop --out $(RUN_DIR)/comparison

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: lint
	$(BIN)/pytest

bench: $(STAMP)
	$(BIN)/python tools/bench_controller.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
