#!/usr/bin/env bash
# Set up, build the FMUs and .ssp archives into dist/, and run the case studies with their figures into results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/vesselpf build --dest dist
.venv/bin/vesselpf run sine --out results/sine
.venv/bin/vesselpf run zigzag --out results/zigzag
.venv/bin/vesselpf run sine-limited --out results/sine-limited
.venv/bin/vesselpf run zigzag-limited --out results/zigzag-limited
.venv/bin/vesselpf check sine --results results/sine/results.csv
.venv/bin/vesselpf check zigzag --results results/zigzag/results.csv
echo "results and figures: results/sine, results/zigzag, results/sine-limited, results/zigzag-limited"
