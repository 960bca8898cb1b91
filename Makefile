# Two commands on a fresh machine (python3 >= 3.11, pip, make): `make run` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast bench install clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[all]"
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/collocate run plot.animation.enabled=true
	@echo "Results: outputs/ (inspect one with: $(BIN)/collocate inspect outputs/<system>/<stage>.h5)"

test: $(STAMP)
	$(BIN)/lint-imports --no-cache    # layer contracts of pyproject.toml [tool.importlinter]
	$(BIN)/python -m pytest -n 2 --durations=15

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_pipeline.py
	$(BIN)/python benchmarks/bench_soft.py
	$(BIN)/python benchmarks/bench_closed_loop.py

clean:
	rm -rf $(VENV) build *.egg-info outputs/multirun
