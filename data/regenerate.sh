#!/usr/bin/env bash
# Regenerate every file in data/ from the hydrolab CLI (deterministic: same seeds, same bytes).
# Run from the repository root with the package installed (make install), e.g.
#   PATH=.venv/bin:$PATH bash data/regenerate.sh   (or set HYDROLAB=path/to/hydrolab)
set -euo pipefail
cd "$(dirname "$0")/.."
HL=${HYDROLAB:-hydrolab}

# Fig. 2 validation experiments (docs/model.md §2.5), synthetic, thesis truth (Table 2)
$HL testbed --experiment fig2-case1 --seed 1 --out data/fig2_case1.csv
$HL testbed --experiment fig2-case2 --seed 2 --out data/fig2_case2.csv
$HL testbed --experiment fig2-case3 --seed 3 --out data/fig2_case3.csv

# F/T sensor calibration (docs/model.md §9-10, issue 5): synthetic Omega160 .cal and sessions of one
# sensor drifted 3 % from it (same --sensor-seed = same drifted sensor in every session)
mkdir -p data/calibration
$HL sensor omega160 --calibration SI-1500-240 --seed 0 --out data/calibration/omega160_synthetic.cal
CAL_SIM="$HL sensor simulate --matrix data/calibration/omega160_synthetic.cal --drift 3 --sensor-seed 7"
$CAL_SIM --design ccd --seed 1 --out data/calibration/session_ccd.csv
$CAL_SIM --design standard --loads 6 --seed 2 --out data/calibration/session_standard6.csv
$CAL_SIM --design axes --loads 12 --seed 4 --out data/calibration/session_axes12.csv
$CAL_SIM --design random --loads 40 --seed 3 --out data/calibration/validation_random40.csv
