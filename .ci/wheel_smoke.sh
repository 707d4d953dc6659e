#!/usr/bin/env bash
# The course outside a checkout, as a lecturer adopting it would try it: build the wheel, install
# it (not editable) into a fresh virtual environment, and from an empty folder elsewhere run
# replicate, export-controller, student-version and notebook 03 against the installed package.
#   .ci/wheel_smoke.sh [REQUIREMENTS]   (default: the pins of environment.txt as constraints)
# With REQUIREMENTS (e.g. binder/requirements.txt) the venv is built from that file alone.
#   .ci/wheel_smoke.sh --install DIR [REQUIREMENTS], then .ci/wheel_smoke.sh --run DIR
# do the same in two steps, the venv kept in the new folder DIR between them (CI installs first and
# runs the smoke later, beside other tests).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
phase=both
case "${1:-}" in
  --install|--run)
    [ $# -ge 2 ] || { echo "wheel smoke: $1 needs a folder"; exit 2; }
    phase=${1#--}; WORK=$2; shift 2
    if [ "$phase" = install ]; then
      [ ! -e "$WORK" ] || { echo "wheel smoke: $WORK exists; --install wants a new folder"; exit 2; }
      mkdir -p "$WORK"
    else
      [ -x "$WORK/venv/bin/python" ] || { echo "wheel smoke: no venv in $WORK (run --install first)"; exit 2; }
    fi ;;
  *) WORK="$(mktemp -d)"; trap 'rm -rf "$WORK"' EXIT ;;
esac
PY="$WORK/venv/bin/python"

if [ "$phase" != run ]; then
python3.11 -m venv "$WORK/venv"
t_install=$SECONDS
if [ $# -gt 0 ]; then
  # exactly what the file says, from the checkout's root (as repo2docker runs it)
  (cd "$ROOT" && "$PY" -m pip install -q -r "$1") 2> "$WORK/pip.log" || { cat "$WORK/pip.log"; exit 1; }
else
  grep -v '^-e ' "$ROOT/environment.txt" > "$WORK/constraints.txt"
  "$PY" -m pip wheel -q --no-deps -w "$WORK/dist" "$ROOT" 2> "$WORK/pip.log" || { cat "$WORK/pip.log"; exit 1; }
  wheel=("$WORK"/dist/invpend-*.whl)
  "$PY" -m pip install -q -c "$WORK/constraints.txt" "${wheel[0]}[lecturer,course]" 2> "$WORK/pip.log" || { cat "$WORK/pip.log"; exit 1; }
fi
echo "wheel smoke: install $((SECONDS - t_install)) s"
fi
[ "$phase" = run ] || echo $# > "$WORK/requirements_given"  # 1: built from REQUIREMENTS, not the wheel
[ "$phase" != install ] || exit 0

t_run=$SECONDS
# a copy of the course notebooks, as a lecturer downloads them; nothing else of the checkout
mkdir -p "$WORK/course" "$WORK/elsewhere"
cp -r "$ROOT/notebooks" "$WORK/course/notebooks"
cd "$WORK/elsewhere"
export PYTHONHASHSEED=0 OPENBLAS_NUM_THREADS=1
unset PYTHONPATH
"$PY" - "$ROOT" "$(cat "$WORK/requirements_given")" <<'PYEOF'
import pathlib, sys
import invpend
where = pathlib.Path(invpend.__file__).resolve()
root = pathlib.Path(sys.argv[1]).resolve()
if sys.argv[2] == "0":  # the wheel, not the checkout
    assert root not in where.parents and "site-packages" in where.parts, f"invpend imported from {where}"
print("wheel smoke: invpend imported from", where.parent)
print("wheel smoke: Table 1 m =", invpend.paper.table1().m)
PYEOF
"$PY" -m invpend replicate --report-dir report > replicate.txt
grep -q "^## Summary" report/report.md && test -s report/claims.json && test -s report/table3.png \
  || { echo "wheel smoke: replicate wrote no full report"; ls report; exit 1; }
"$PY" -m invpend export-controller controller > /dev/null
test -n "$(ls controller)"
"$PY" -m invpend student-version student --notebooks "$WORK/course/notebooks" > /dev/null
test -f student/03_state_equations.ipynb
"$WORK/venv/bin/jupyter" nbconvert --to notebook --execute --output-dir executed \
  --ExecutePreprocessor.timeout=120 "$WORK/course/notebooks/03_state_equations.ipynb" 2> nbconvert.log \
  || { cat nbconvert.log; exit 1; }
test -s executed/03_state_equations.ipynb
echo "wheel smoke: replicate, export-controller, student-version, notebook 03 passed ($((SECONDS - t_run)) s)"
