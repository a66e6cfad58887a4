#!/usr/bin/env bash
# The test command: set up (idempotent) and run the default test suite (slow tests excluded).
#   bash scripts/test.sh                 # the locked set (requirements/dev.lock), as CI runs it
#   bash scripts/test.sh --latest        # drift check: the newest allowed releases, in .venv-latest
#   bash scripts/test.sh [--latest] -m slow   # further arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv
if [ "${1:-}" = --latest ]; then
  shift
  venv=.venv-latest
  bash scripts/setup.sh --latest
else
  bash scripts/setup.sh
fi
. "$venv/bin/activate"
pip freeze --exclude-editable > "$venv/installed.txt"  # what this run tested, for the record
ruff check src tests
python -m pytest -q --durations=10 "$@"
