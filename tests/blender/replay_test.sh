#!/usr/bin/env bash
# ctest "blender: ...": dtx's long-clip outputs replayed by Blender's own glTF
# importer (tests/blender/replay.py) against the frames dtx transferred.
# CesiumMan's walk at 50 fps (101 frames, so the default basis) onto the
# remeshed CesiumMan (tests/data/gltf/CesiumMan/cesiumman-remesh.obj, no
# markers: the rest meshes overlap):
#   default (nonnegative weights): every key within the basis error dtx reports;
#   --max-error 0 (one target per frame): within float storage;
#   --weights signed: printed, not asserted (Blender 3.4 clamps shape keys to
#   the slider range it sets from the first keys: docs/output.md).
# Skips (exit 77, ctest SKIP_RETURN_CODE) when Blender or its numpy is not
# installed: Blender is an optional, heavy check (apt-get install blender
# python3-numpy).
# Usage: replay_test.sh DTX_EXE SOURCE_DIR
set -euo pipefail
dtx="$1"
root="$2"
if ! command -v blender > /dev/null; then
  echo "blender replay: skipped: blender is not installed (apt-get install blender python3-numpy)"
  exit 77
fi
if ! blender -b --factory-startup --python-exit-code 3 --python-expr "import numpy" > /dev/null 2>&1; then
  echo "blender replay: skipped: Blender's Python has no numpy (apt-get install python3-numpy)"
  exit 77
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
src="$root/tests/data/gltf/CesiumMan/CesiumMan.glb"
tgt="$root/tests/data/gltf/CesiumMan/cesiumman-remesh.obj"
fail=0
replay() {  # name, dtx options...
  local name="$1"
  shift
  "$dtx" -q retarget "$src" "$tgt" --fps 50 -o "$work/$name.glb" --frames-obj "$work/$name-frames" \
    --report "$work/$name-report.json" "$@"
  blender -b --factory-startup --python-exit-code 3 --python "$root/tests/blender/replay.py" -- \
    "$work/$name.glb" "$work/$name-frames" "$work/$name-blender.json" > "$work/$name-blender.log" 2>&1 ||
    { cat "$work/$name-blender.log"; echo "blender replay: $name: Blender failed"; exit 1; }
}
check() {  # name, python condition on r (dtx report counts) and b (Blender replay), what it means
  if python3 - "$work/$1-report.json" "$work/$1-blender.json" "$2" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))["counts"]
b = json.load(open(sys.argv[2]))
sys.exit(0 if eval(sys.argv[3]) else 1)
PY
  then echo "blender replay: $1: ok: $3"
  else echo "blender replay: $1: FAILED: $3"; cat "$work/$1-blender.json"; fail=1
  fi
}
replay default
replay exact --max-error 0
replay signed --weights signed
for n in default exact signed; do
  python3 -c "import json,sys; b=json.load(open(sys.argv[1])); print('blender replay: %s: %d keys, %d shape keys, worst vertex %.3g of the diagonal, weights %.3g..%.3g, sliders %.3g..%.3g (Blender %s)' % (sys.argv[2], b['keys'], b['shape_keys'], b['worst_fraction'], b['weights_min'], b['weights_max'], b['slider_min'], b['slider_max'], b['blender']))" "$work/$n-blender.json" "$n"
done
check default "b['keys'] == r['frames'] == 101 and b['shape_keys'] == r['basis_size'] and b['worst_fraction'] <= r['basis_error'] + 2e-6" \
  "every key within the reported basis error (+ float storage)"
check default "0 <= b['weights_min'] and b['weights_max'] <= 1 and b['slider_min'] <= b['weights_min']" \
  "weights in [0, 1], inside Blender's slider range"
check exact "b['keys'] == b['shape_keys'] == 101 and b['worst_fraction'] <= 2e-6" "one target per frame, within float storage"
exit $fail
