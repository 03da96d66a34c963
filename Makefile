# The two commands of the README. Each does all of its own set-up on a fresh machine:
# create .venv if missing, install the pinned environment and the package, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hydrolab-installed
export HYDROLAB_FAST ?= 0
export MPLBACKEND := Agg

.PHONY: test reproduce install lint bench clean clean-cache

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

# Regenerate the synthetic data, run the studies, then every notebook, and build the report
# in reports/. `make reproduce HYDROLAB_FAST=1` runs the notebooks in their fast mode.
reproduce: $(STAMP)
	HYDROLAB=$(CURDIR)/$(BIN)/hydrolab bash data/regenerate.sh
	mkdir -p reports
	$(BIN)/hydrolab identify data/fig2_case1.csv data/fig2_case2.csv data/fig2_case3.csv \
	    --free cs,k,zeta,wn,Fc,Fs,kv,Li --channels xp,p1,p2,us --initial-state estimate \
	    --chains 2 --draws 1500 --tune 1500 --seed 1 --no-progress --out reports/posterior_fig2.nc
	$(BIN)/hydrolab tune --controller pid --method bfpso --max-evals 300 --seed 1 \
	    --out reports/tune_pid.json
	for s in pressure-disturbance mass-disturbance adversarial wrong-model; do \
	    $(BIN)/hydrolab cosim --scenario $$s --seed 1 --out reports/cosim_$$s.csv || exit 1; done
	$(BIN)/hydrolab report --notebooks notebooks --data data --out reports \
	    $(if $(filter 1,$(HYDROLAB_FAST)),--fast)

# The side-by-side benchmarks need the peers of benchmarks/requirements.txt.
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -r benchmarks/requirements.txt
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean: clean-cache
	rm -rf $(VENV) .pytest_cache .ruff_cache build *.egg-info

# numba's on-disk cache (cache=True) is keyed on each file's own source: after editing a module
# whose jitted functions others inline or call (hydrolab/plant/vmath.py, kernels.py), drop it.
clean-cache:
	find hydrolab -name '*.nbi' -delete -o -name '*.nbc' -delete
