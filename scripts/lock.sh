#!/usr/bin/env bash
# Refresh requirements/dev.lock: every package of the dev/test environment pinned, with hashes,
# compiled from pyproject.toml's ranges (extra "dev" and the build backend) by pip-tools.
#   bash scripts/lock.sh            # then run `bash scripts/test.sh` and commit the lock if green
# pip-tools rather than uv: it resolves with pip and pip's configuration, so it sees the CPU
# build of torch that lies on this machine's disk (uv only asks PyPI, whose torch is a multi-GB
# CUDA build). torch is held at that build by requirements/torch-cpu.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=$(mktemp -d)
trap 'rm -rf "$tools"' EXIT
python3 -m venv "$tools"
"$tools/bin/python" -m pip install -q "pip-tools>=7.4"
"$tools/bin/pip-compile" -q --generate-hashes --allow-unsafe --strip-extras \
    --extra dev --all-build-deps --constraint requirements/torch-cpu.txt \
    --no-emit-index-url --no-emit-find-links \
    --output-file requirements/dev.lock pyproject.toml
echo "requirements/dev.lock: $(grep -c '^[a-z0-9]' requirements/dev.lock) packages pinned"
