# Sourced by the scripts: make sure .venv exists and holds this project and its dependencies.
# EXTRAS (optional) names the project's extras to install as well (scripts/test: "test").
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3}"
EXTRAS="${EXTRAS:-}"
if [ ! -x "$VENV/bin/python" ]; then
  echo "setting up $VENV (first run)"
  "$PY" -m venv "$VENV"
fi
SUM="$(cksum < "$ROOT/pyproject.toml" | cut -d' ' -f1)"
STAMP="$VENV/.installed-$SUM${EXTRAS:+-$EXTRAS}"
if [ ! -f "$STAMP" ]; then
  echo "installing the project${EXTRAS:+ with [$EXTRAS]} into $VENV"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --quiet -e "$ROOT${EXTRAS:+[$EXTRAS]}"
  touch "$STAMP" "$VENV/.installed-$SUM"
fi
export PATH="$VENV/bin:$PATH"
cd "$ROOT"
# the compiled kernels: built once after an install or a change (~15 s), then loaded from the cache
python -m gcs.inprocess
