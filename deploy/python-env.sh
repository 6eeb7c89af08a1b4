#!/usr/bin/env bash
# Create (idempotently) the Python virtual environment at .venv/ in the repo root and
# install into it the pinned packages of services/mujoco/requirements.txt (MuJoCo, numpy,
# iceoryx2: the MuJoCo bridges and the pushing-data generator) and the bridge SDK
# (pip install services/bridge-sdk/python, as CI does). Prints the venv's python path on
# stdout.
#
#   deploy/python-env.sh
#
# Environment: PYTHON (interpreter that creates the venv; default python3).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
venv="$here/.venv"
req="$here/services/mujoco/requirements.txt"
sdk="$here/services/bridge-sdk/python"
if [ ! -x "$venv/bin/python" ]; then
    "${PYTHON:-python3}" -m venv "$venv" >&2
fi
# Skip pip when the installed set already matches the pins and the SDK's sources (fast
# re-runs, works offline); an edit to the SDK reinstalls it.
stamp="$venv/.requirements.sha256"
want="$(cat "$req" "$sdk/pyproject.toml" "$sdk"/aura_bridge/*.py | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    # The SDK's one dependency (iceoryx2) is pinned in requirements.txt too; a reinstall
    # makes the venv's copy this checkout's even when its version number has not changed.
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$sdk" >&2
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
