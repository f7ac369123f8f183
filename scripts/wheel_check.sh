#!/usr/bin/env bash
# Wheel check: build the wheel, check that it carries the bundled checkpoints and examples,
# install it into a fresh virtual environment (no source tree on the path), and complete a
# bundled example from a folder outside the source tree, without network where the OS allows
# it (unshare -rn). Fails loudly at the first step that does not work.
#
# Usage: scripts/wheel_check.sh [PYTHON]   (PYTHON: an interpreter with pip; default .venv's)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PY=${1:-$ROOT/.venv/bin/python}
PY=$(cd "$(dirname "$PY")" && pwd)/$(basename "$PY")  # absolute, the venv's own path kept
WORK=$ROOT/.whl
START=$SECONDS

fail() { echo "wheel check FAILED: $*" >&2; exit 1; }
step() { echo "wheel check [$((SECONDS - START)) s]: $*"; }

rm -rf "$WORK" "$ROOT/build"
mkdir -p "$WORK/dist" "$WORK/run"

step "building the wheel"
"$PY" -m pip wheel "$ROOT" --no-deps -q -w "$WORK/dist" || fail "pip wheel did not build"
rm -rf "$ROOT/build"
WHEEL=$(ls "$WORK"/dist/sgpredict-*.whl) || fail "no wheel in $WORK/dist"

step "checking $(basename "$WHEEL") carries the checkpoints and examples"
"$PY" - "$WHEEL" <<'PYEOF' || fail "the wheel lacks bundled files"
import json, sys, zipfile
from pathlib import Path

names = set(zipfile.ZipFile(sys.argv[1]).namelist())
listed = json.loads(Path("checkpoints/manifest.json").read_text())["files"]
need = [f"checkpoints/{n}" for n in [*listed, "manifest.json"]]
need += [f"examples/{p.name}" for p in Path("examples").glob("*.json")]
missing = [n for n in need if f"sgpredict/_bundled/{n}" not in names]
if missing:
    sys.exit(f"{sys.argv[1]}: missing {', '.join(missing)}")
print(f"  {len(names)} files, {len(need)} bundled ones present")
PYEOF

step "installing it into a fresh virtual environment"
BASE=$("$PY" -c 'import sys; print(sys._base_executable)')
"$BASE" -m venv --without-pip "$WORK/venv" || fail "cannot make a virtual environment"
# torch pinned first (an unpinned one may resolve to a CUDA build); the rest as the wheel says.
"$PY" -m pip --python "$WORK/venv/bin/python" install -q --no-compile torch==2.13.0 "$WHEEL" \
    || fail "pip could not install $WHEEL"

NET=()
if unshare -rn true 2>/dev/null; then NET=(unshare -rn); fi
SG="$WORK/venv/bin/sgpredict"
cd "$WORK/run"
step "completing an example in $PWD${NET[*]:+ (no network)}"
"${NET[@]}" "$WORK/venv/bin/python" -c '
import sys, sgpredict
from sgpredict.checkpoints import bundled_checkpoint_dir
assert sgpredict.__file__.startswith(sys.prefix), f"imported {sgpredict.__file__}, not the wheel"
assert bundled_checkpoint_dir().is_relative_to(sys.prefix), bundled_checkpoint_dir()
' || fail "the installed package is not the one from the wheel"
"${NET[@]}" "$SG" examples || fail "sgpredict examples"
"${NET[@]}" "$SG" complete examples/apartment_partial.json -o out.json --seed 0 \
    || fail "sgpredict complete"
"${NET[@]}" "$SG" validate out.json || fail "the completed scene graph is invalid"
step "OK"
