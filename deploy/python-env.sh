#!/usr/bin/env bash
# Create (idempotently) the Python virtual environment at .venv/ in the repo root and
# install the pinned packages of services/mujoco/requirements.txt into it (MuJoCo and
# numpy, for the pushing-data generator). Prints the venv's python path on stdout.
#
#   deploy/python-env.sh
#
# Environment: PYTHON (interpreter that creates the venv; default python3).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
venv="$here/.venv"
req="$here/services/mujoco/requirements.txt"
if [ ! -x "$venv/bin/python" ]; then
    "${PYTHON:-python3}" -m venv "$venv" >&2
fi
# Skip pip when the installed set already matches the pins (fast re-runs, works offline).
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
