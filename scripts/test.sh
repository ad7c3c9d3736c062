#!/usr/bin/env bash
# Set up and run what CI runs: ruff (lint and format check), then the whole test suite in one pytest process.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/python -m pytest -q -p no:cacheprovider "$@"
