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
  echo "installing the project${EXTRAS:+ with [$EXTRAS]} and its dependencies into $VENV"
  echo "(from PyPI: about 1 GB once installed${EXTRAS:+, 2.5 GB with the test tools}; minutes on a fresh machine; pip's lines follow)"
  "$VENV/bin/python" -m pip install --quiet --upgrade pip
  "$VENV/bin/python" -m pip install --progress-bar off -e "$ROOT${EXTRAS:+[$EXTRAS]}" \
    | grep --line-buffered -E "^(Collecting|Installing|Successfully)" || true
  "$VENV/bin/python" -c "import fc, gcs, sitl" || { echo "the install failed (see pip's lines above)"; exit 1; }
  touch "$STAMP" "$VENV/.installed-$SUM"
fi
export PATH="$VENV/bin:$PATH"
# (the caller's working directory is kept: a relative path given to a script means what the shell means)
# the compiled kernels: built once after an install or a change (~15 s), then loaded from the cache
python -m gcs.runs.inprocess
