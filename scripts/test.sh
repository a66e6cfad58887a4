#!/usr/bin/env bash
# The test command: set up (idempotent) and run the default test suite (slow tests excluded).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
. .venv/bin/activate
ruff check src tests
python -m pytest -q --durations=10 "$@"
