# The two commands of the README. Each does all of its own set-up on a fresh machine:
# create .venv if missing, install the pinned environment and the package, then run.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.hydrolab-installed
export HYDROLAB_FAST ?= 0
export MPLBACKEND := Agg

.PHONY: test reproduce install lint bench clean clean-cache docs browser-test

$(STAMP): environment.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r environment.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check hydrolab tests benchmarks notebooks

test: $(STAMP)
	$(BIN)/ruff check hydrolab tests benchmarks notebooks
	HYDROLAB_FAST=1 $(BIN)/python -m pytest -q -m "not slow"

# Regenerate the synthetic data, identify the Fig. 2 logs, then run every notebook (two kernels
# at a time, longest first once their times are known) and build the report in reports/ (open
# reports/index.html). The co-simulations and tunings are run by notebooks 03-04 themselves
# (no separate CLI steps computing them a second time). `make reproduce HYDROLAB_FAST=1` runs the notebooks in
# their fast mode; `make reproduce FULL=1` uses thesis-scale settings and shows progress;
# `make reproduce REGENERATE=0` keeps data/ as it is (your own rig's logs and sessions).
# Each step is keyed by the hash of its inputs (command line, input files, hydrolab's source) in
# reports/steps.json: a step whose inputs did not change is not recomputed (nor is a notebook).
# The README's images (docs/img) are rewritten from the report.
FULL ?= 0
REGENERATE ?= 1
STEP := $(BIN)/python -m hydrolab.report.steps reports/steps.json
# The identification of the default mode: notebook 02 shows this posterior (same logs by
# sha256, same settings as its default RUN); fast mode and FULL=1 (DRAM on 12 free parameters,
# with progress) identify inside notebook 02, so the step runs only in the default mode.
# imh (the default sampler) stops when R-hat <= 1.01 and bulk ESS >= 400; --draws is its cap
# (exit 3 if not met). Measured: converged after 704 draws per chain, 97 s (2 cores, shared).
IDENT := $(if $(filter 1,$(FULL) $(HYDROLAB_FAST)),,identify)
IDENT_STEP = $(STEP) identify --in $(FIG2) --out reports/posterior_fig2.nc -- \
    $(BIN)/hydrolab identify $(FIG2) \
    --free cs,k,zeta,wn,Fc,Fs,kv,Li --channels xp,p1,p2,us --initial-state estimate \
    --chains 4 --draws 5000 --predictive 200 --seed 1 --no-progress --out reports/posterior_fig2.nc
ifeq ($(FULL),1)
REPORT_RUN := --full
else
REPORT_RUN := $(if $(filter 1,$(HYDROLAB_FAST)),--fast)
endif
FIG2 := data/fig2_case1.csv data/fig2_case2.csv data/fig2_case3.csv
CAL  := $(addprefix data/calibration/,omega160_synthetic.cal session_ccd.csv \
        session_standard6.csv session_axes12.csv validation_random40.csv)

reproduce: $(STAMP)
	mkdir -p reports
	$(if $(filter 1,$(REGENERATE)),$(STEP) data --in data/regenerate.sh --out $(FIG2) $(CAL) -- \
	    env HYDROLAB=$(CURDIR)/$(BIN)/hydrolab bash data/regenerate.sh)
	$(if $(IDENT),$(IDENT_STEP))
	$(BIN)/hydrolab report --notebooks notebooks --data data --out reports $(REPORT_RUN) \
	    --jobs 2 --readme-img docs/img --readme README.md

# docs/cli.md is generated from the argument parser (a test checks it is current).
docs: $(STAMP)
	$(BIN)/python -m hydrolab.commands._clidoc > docs/cli.md.tmp && mv docs/cli.md.tmp docs/cli.md

# Open the report in a real headless browser (Debian's chromium + chromedriver, installed here
# when missing): no console error, every image decoded, every contents link resolves; writes
# reports/index.png. Builds the fast report first when there is none.
browser-test: $(STAMP)
	command -v chromium >/dev/null && command -v chromedriver >/dev/null || \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	      chromium chromium-driver; }
	test -f reports/index.html || $(BIN)/hydrolab report --notebooks notebooks --data data \
	    --out reports --fast
	$(BIN)/python -m hydrolab.report.browser reports/index.html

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
