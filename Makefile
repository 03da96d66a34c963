# The two commands of the README. Each does all of its own set-up on a fresh machine:
# create .venv if missing, install the pinned environment and the package, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hydrolab-installed
export HYDROLAB_FAST ?= 0
export MPLBACKEND := Agg

.PHONY: test reproduce install lint bench clean

$(STAMP): environment.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check hydrolab tests benchmarks

test: $(STAMP)
	$(BIN)/ruff check hydrolab tests benchmarks
	HYDROLAB_FAST=1 $(BIN)/python -m pytest -q -m "not slow"

# Regenerate the synthetic data, then run every notebook and build the report in reports/.
reproduce: $(STAMP)
	HYDROLAB=$(CURDIR)/$(BIN)/hydrolab bash data/regenerate.sh
	mkdir -p reports
	$(BIN)/hydrolab tune --controller pid --method bfpso --max-evals 300 --seed 1 \
	    --out reports/tune_pid.json
	for s in pressure-disturbance mass-disturbance adversarial wrong-model; do \
	    $(BIN)/hydrolab cosim --scenario $$s --seed 1 --out reports/cosim_$$s.csv || exit 1; done
	$(BIN)/hydrolab report --notebooks notebooks --data data --out reports

# The side-by-side benchmarks need the peers of benchmarks/requirements.txt.
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -r benchmarks/requirements.txt
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info
