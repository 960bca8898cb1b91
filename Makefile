# Two commands on a fresh machine (python3 >= 3.11, pip, make): `make run` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast bench install clean

# One progress line; pip's own output goes to $(LOG) and is printed only when the install fails.
LOG    := $(VENV)/install.log

$(STAMP): pyproject.toml
	@echo "Installing collocate and its dependencies into $(VENV)/ (about 1-2 minutes; log: $(LOG)) ..."
	@$(PYTHON) -m venv $(VENV)
	@$(BIN)/python -m pip install --quiet --upgrade pip > $(LOG) 2>&1 || { cat $(LOG); exit 1; }
	@$(BIN)/python -m pip install --quiet -e ".[all]" >> $(LOG) 2>&1 || { cat $(LOG); exit 1; }
	@touch $(STAMP)
	@echo "Installed: $(BIN)/collocate (or \`source $(VENV)/bin/activate\` to have \`collocate\` on your PATH)"

install: $(STAMP)

run: $(STAMP)
	$(BIN)/collocate run plot.animation.enabled=true
	@echo "Results: outputs/soft_arm/default/ (list every run: $(BIN)/collocate runs; inspect one: $(BIN)/collocate inspect outputs/<system>/<key>/<stage>.h5)"

test: $(STAMP)
	$(BIN)/lint-imports --no-cache    # layer contracts of pyproject.toml [tool.importlinter]
	$(BIN)/python -m pytest -n 2 --durations=15

test-fast: $(STAMP)
	$(BIN)/python -m pytest -n 2 -m "not slow"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_run.py
	$(BIN)/python benchmarks/bench_pipeline.py
	$(BIN)/python benchmarks/bench_soft.py
	$(BIN)/python benchmarks/bench_closed_loop.py
	$(BIN)/python benchmarks/bench_startup.py
	$(BIN)/python benchmarks/bench_scaling.py
	$(BIN)/python benchmarks/bench_sweep.py
	$(BIN)/python benchmarks/bench_jacobian.py
	$(BIN)/python benchmarks/bench_gains.py
	$(BIN)/python benchmarks/bench_plot.py

clean:
	rm -rf $(VENV) build *.egg-info outputs/multirun
