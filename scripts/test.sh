#!/usr/bin/env bash
# Set up and run the whole test suite (what CI runs): one pytest process per test module, two at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python scripts/run_tests.py "$@"
