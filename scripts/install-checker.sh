#!/usr/bin/env bash
# Install the Storm model checker (stormpy, pinned in requirements/checker.txt) into a Python environment.
# Usage: bash scripts/install-checker.sh [python]   (default: the project venv's python). Called on first use by
# uas_controller.model_check; about 40 s on a 2-core machine (one 49 MB manylinux wheel for CPython 3.11+).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
python=${1:-$root/.venv/bin/python}
"$python" -c "import stormpy" 2>/dev/null && exit 0
echo "[install-checker] pip install -r requirements/checker.txt (Storm model checker) into $python" >&2
"$python" -m pip install --quiet --disable-pip-version-check -r "$root/requirements/checker.txt"
"$python" -c "import stormpy; print('[install-checker] stormpy', stormpy.__version__)" >&2
