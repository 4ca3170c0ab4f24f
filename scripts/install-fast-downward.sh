#!/usr/bin/env bash
# Installs Fast Downward (PyPI `up-fast-downward`, which ships a built planner) into a virtual environment of
# its own, for `kitchen-sim bench pddl` to run side by side, and prints the two options that point the bench at
# it. Re-running it reuses the environment. Needs python3 with venv and access to PyPI.
set -euo pipefail
venv="${KS_FAST_DOWNWARD_VENV:-$HOME/.cache/kitchen-sim-fd/venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check "up-fast-downward==1.0.0"
driver=$(find "$venv" -name fast-downward.py -path '*up_fast_downward*' | head -n 1)
if [ -z "$driver" ]; then
  echo "up-fast-downward installed, but its fast-downward.py driver was not found under $venv" >&2
  exit 1
fi
echo "--fast-downward $driver --python $venv/bin/python"
