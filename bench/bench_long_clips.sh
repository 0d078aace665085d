#!/usr/bin/env bash
# Long clips (issue 11): wall time, peak RSS and output size of `dtx retarget`
# for many frames, with the default output (a basis beyond 64 frames) and with
# --max-error 0 (one morph target per frame). Prints one markdown table row a run
# (docs/benchmarks.md, "Long clips"). Not a test.
#   CesiumMan self-transfer, its 2 s walk sampled at --fps 50 / 500 / 5000
#   (101 / 1001 / 10001 frames);
#   the ten horse poses looped 100 times onto the camel (1000 frames, markers).
# Run from the project root after building: bench/bench_long_clips.sh [build-dir] [--no-10k-exact]
# (--no-10k-exact leaves out the 10001-frame run with one target per frame,
# which writes about 0.8 GB, and needs as much again beside it while writing.)
set -uo pipefail
build="build"
exact10k=1
for a in "$@"; do
  case "$a" in
    --no-10k-exact) exact10k=0 ;;
    *) build="$a" ;;
  esac
done
root="$(cd "$(dirname "$0")/.." && pwd)"
cesium="$root/tests/data/gltf/CesiumMan/CesiumMan.glb"
sumner="$root/tests/data/sumner"
for f in "$cesium" "$sumner/horse-reference.obj" "$sumner/camel-reference.obj" "$sumner/horse-camel.cons"; do
  if [ ! -f "$f" ]; then
    echo "bench_long_clips: skipped: $f not found"
    exit 0
  fi
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
# 1000 camel frames: the ten poses in order, 100 times (links, so no copies)
mkdir -p "$work/poses"
poses=()
for i in $(seq 0 999); do
  src="$sumner/horse-poses/horse-$(printf %02d $((i % 10 + 1))).obj"
  dst="$work/poses/pose-$(printf %04d "$i").obj"
  ln -s "$src" "$dst"
  poses+=("$dst")
done

echo "| input | frames | output | wall s | peak RSS MiB | output bytes | targets | error / diag | sample s | transfer s | write s |"
echo "|---|---|---|---|---|---|---|---|---|---|---|"
run() {  # label, output label, dtx retarget arguments...
  local label="$1" out="$2"
  shift 2
  rm -f "$work/out.glb" "$work/report.json"
  if ! /usr/bin/time -f "%e %M" -o "$work/time" "$build/dtx" -q retarget "$@" -o "$work/out.glb" \
      --report "$work/report.json" > "$work/log" 2>&1; then
    echo "| $label | | $out | failed: $(tail -n 1 "$work/log" | cut -c1-160) |"
    return
  fi
  read -r wall rss < "$work/time"
  python3 - "$work/report.json" "$label" "$out" "$wall" "$rss" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
c = r["counts"]
t = {x["phase"]: x["seconds"] for x in r["timings"]}
err = "%.2e" % c["basis_error"] if c.get("basis_size") else "exact"
print("| %s | %d | %s | %.2f | %d | %d | %d | %s | %.2f | %.2f | %.2f |" % (
    sys.argv[2], c["frames"], sys.argv[3], float(sys.argv[4]), int(sys.argv[5]) // 1024, c["output_bytes"],
    c["morph_targets_written"], err, t.get("sample", 0), t.get("transfer", 0), t.get("write", 0)))
EOF
}
for fps in 50 500 5000; do
  run "CesiumMan --fps $fps" default "$cesium" "$cesium" --fps "$fps"
  if [ "$fps" != 5000 ] || [ "$exact10k" = 1 ]; then
    run "CesiumMan --fps $fps" "--max-error 0" "$cesium" "$cesium" --fps "$fps" --max-error 0
  fi
done
camel=("$sumner/horse-reference.obj" "$sumner/camel-reference.obj" --markers "$sumner/horse-camel.cons"
       --source-frames "${poses[@]}")
run "horse poses x100 onto the camel" default "${camel[@]}"
run "horse poses x100 onto the camel" "--max-error 0" "${camel[@]}" --max-error 0
