#!/usr/bin/env bash
# The headline benchmark: the ten horse poses onto the camel (Sumner's data),
# OBJ in, GLB out, through the dtx command: cold (empty correspondence cache)
# and warm (cache filled). Prints wall time, peak RSS and the report's phases.
# Run from the project root after building: bench/headline.sh [build-dir]
set -euo pipefail
build="${1:-build}"
data="$(cd "$(dirname "$0")/.." && pwd)/../shared/data/sumner"
for f in horse-reference.obj camel-reference.obj horse-camel.cons horse-poses/horse-01.obj; do
  if [ ! -f "$data/$f" ]; then
    echo "headline: skipped: $data/$f not found (benchmarks read the asset store ../shared/data beside the repository)"
    exit 0
  fi
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for run in cold warm warm; do
  /usr/bin/time -f "%e %M" -o "$work/time" "$build/dtx" -q retarget "$data/horse-reference.obj" \
    "$data/camel-reference.obj" --source-frames "$data"/horse-poses/horse-*.obj \
    --markers "$data/horse-camel.cons" --cache-dir "$work/cache" -o "$work/camel.glb" --report "$work/report.json"
  read -r wall rss < "$work/time"
  phases=$(python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(', '.join('%s %.3f' % (t['phase'], t['seconds']) for t in d['timings']))" "$work/report.json")
  printf '%-5s wall %5.2f s  peak %4d MiB  | %s\n' "$run" "$wall" $((rss / 1024)) "$phases"
done
printf 'output %d bytes\n' "$(stat -c %s "$work/camel.glb")"
