#!/usr/bin/env bash
# Create the virtual environment and install smarl into it.
#   bash scripts/setup.sh            # .venv: exactly requirements/dev.lock (hash-checked), then
#                                    # smarl editable; the set CI was green with
#   bash scripts/setup.sh --latest   # .venv-latest: the newest releases pyproject's ranges allow
#                                    # (the drift check; see scripts/test.sh --latest)
# Both use the CPU build of torch 2.13.0 that lies on this machine's disk (a plain
# `pip install torch` would pull a multi-GB CUDA build).
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-locked}
case "$mode" in
  locked) venv=.venv ;;
  --latest) venv=.venv-latest ;;
  *) echo "setup.sh: unknown option $mode (use --latest or nothing)" >&2; exit 2 ;;
esac
python3 -m venv "$venv"
. "$venv/bin/activate"
if [ "$mode" = locked ]; then
  # --no-deps: the lock already lists every dependency; --no-build-isolation: build smarl with
  # the locked setuptools instead of whatever is newest.
  python -m pip install -q --require-hashes --no-deps -r requirements/dev.lock
  python -m pip install -q --no-deps --no-build-isolation -e .
else
  python -m pip install -q --upgrade pip
  python -m pip install -q -c requirements/torch-cpu.txt "torch==2.13.0"
  python -m pip install -q --upgrade --upgrade-strategy eager \
    -c requirements/torch-cpu.txt -e ".[dev]"
fi
