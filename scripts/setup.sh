#!/usr/bin/env bash
# Create .venv (if missing) and install vesselpf with its test extras. Idempotent; used by the other scripts.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[dev]"
# ecospy (an FMI importer used in the interoperability tests) needs Debian's TBB runtime
if ! ldconfig -p 2>/dev/null | grep -q "libtbb.so.12"; then
    if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null; then
        (apt-get update -qq && apt-get install -y -qq libtbb12) >/dev/null \
            || echo "warning: could not install libtbb12: the ecospy interoperability test will fail" >&2
    else
        echo "warning: libtbb12 missing (apt-get install libtbb12): the ecospy interoperability test will fail" >&2
    fi
fi
