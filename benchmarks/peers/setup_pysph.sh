#!/usr/bin/env bash
# Create <repo>/.venv-pysph and install PySPH 1.0b2 (built from its sdist) into it.
# Idempotent: exits 0 at once when PySPH already imports from that venv.
#
# Usage: bash benchmarks/peers/setup_pysph.sh
# Env:   PYSPH_VENV  (default <repo>/.venv-pysph)
#        PYSPH_BASE_PYTHON (default /usr/bin/python3 if present, else python3)
#        PYSPH_UNPINNED=1  (ignore pysph-constraints.txt, take the latest deps)
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
VENV="${PYSPH_VENV:-$REPO/.venv-pysph}"
PY="$VENV/bin/python"

if [ -x "$PY" ] && "$PY" -c "import pysph, pysph.examples.dam_break_2d, cyarray, compyle" >/dev/null 2>&1; then
    echo "PySPH already installed in $VENV ($("$PY" -c 'import pysph; print(pysph.__version__)'))"
    exit 0
fi

if [ -n "${PYSPH_BASE_PYTHON:-}" ]; then
    BASE="$PYSPH_BASE_PYTHON"
elif [ -x /usr/bin/python3 ]; then
    BASE=/usr/bin/python3
else
    BASE=python3
fi

command -v gcc >/dev/null || { echo "gcc is required to build PySPH" >&2; exit 1; }

echo "Creating $VENV with $BASE ($("$BASE" --version 2>&1))"
"$BASE" -m venv "$VENV"
PIN=()
if [ -z "${PYSPH_UNPINNED:-}" ]; then
    PIN=(-c "$HERE/pysph-constraints.txt")   # known-good versions
fi
# Build prerequisites (PySPH's sdist is built without isolation against these;
# wheel is needed, else "invalid command 'bdist_wheel'").
"$PY" -m pip install --quiet "${PIN[@]}" numpy cython mako cyarray compyle pytools beaker setuptools wheel
export CC="${CC:-gcc}"
"$PY" -m pip install --quiet "${PIN[@]}" --no-build-isolation "pysph==1.0b2"

"$PY" -c "import pysph, pysph.examples.dam_break_2d; print('PySPH', pysph.__version__, 'installed in', '$VENV')"
"$PY" -m pip freeze > "$VENV/pysph-freeze.txt"
echo "Package versions written to $VENV/pysph-freeze.txt"
