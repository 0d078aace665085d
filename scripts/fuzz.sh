#!/usr/bin/env bash
# Builds the libFuzzer harnesses with clang and runs each for SECONDS (default 60),
# seeded from samples/ and tests/data. Crashes are kept in build-fuzz/crashes.
# `scripts/fuzz.sh smoke` (CI) runs a fixed number of inputs from a fixed random
# seed instead, so the smoke test is the same on every run and every machine.
set -euo pipefail
seconds="${1:-60}"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/scripts/deps.sh"
cd "$here"
[ -f build-fuzz/CMakeCache.txt ] || CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=Release \
  "-DCMAKE_CXX_FLAGS_RELEASE=-O1 -gline-tables-only" \
  -DDTX_FUZZ=ON -DDTX_BUILD_TESTS=OFF -DDTX_BUILD_BENCH=OFF >/dev/null
only="${FUZZ_ONLY:-gltf glb obj off ply stl markers manifest cache fbx}"
targets=()
for h in $only; do targets+=("fuzz_$h"); done
cmake --build build-fuzz -j"$(nproc)" --target "${targets[@]}"
data="$here/tests/data"
seeds=build-fuzz/seeds
mkdir -p "$seeds"/{gltf,glb,obj,off,ply,stl,markers,manifest,cache,fbx} build-fuzz/crashes
cp -f samples/*.gltf "$seeds/gltf/" 2>/dev/null || true
find "$data" -name '*.gltf' -size -400k -exec cp -f {} "$seeds/gltf/" \;
find "$data" -name '*.glb' -size -400k -exec cp -f {} "$seeds/glb/" \;
# GLB seeds beyond the test data's few: dtx's own outputs of the samples
if [ -x build/dtx ] && [ ! -f "$seeds/glb/self.glb" ]; then
  build/dtx -q retarget samples/source.gltf samples/source.gltf -o "$seeds/glb/self.glb" >/dev/null 2>&1 || true
  build/dtx -q convert samples/source.gltf -o "$seeds/glb/convert.glb" >/dev/null 2>&1 || true
fi
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' > "$seeds/obj/tri.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1//1 2//1 4//1 3//1\n' > "$seeds/obj/quad.obj"
cp -f tests/data/hostile/*.obj "$seeds/obj/" 2>/dev/null || true
cp -f tests/data/hostile/*.ply "$seeds/ply/" 2>/dev/null || true
printf 'OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n4 0 1 3 2\n' > "$seeds/off/quad.off"
printf 'ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n' > "$seeds/ply/bin.ply"
printf '\0\0\0\0\0\0\0\0\0\0\0\0\0\0\200\77\0\0\0\0\0\0\0\0\0\0\0\0\0\0\200\77\0\0\3\0\0\0\0\0\0\0\1\0\0\0\2\0\0\0' >> "$seeds/ply/bin.ply"
printf 'solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n' > "$seeds/stl/tri.stl"
find "$data" \( -name '*.ply' -o -name '*.off' -o -name '*.stl' \) -size -400k 2>/dev/null | while read -r f; do
  cp -f "$f" "$seeds/${f##*.}/" 2>/dev/null || true; done
find "$data" -path '*/fbx*/*' -name '*.fbx' -size -400k -exec cp -f {} "$seeds/fbx/" \;
cp -f samples/markers.json "$seeds/markers/"
[ -f "$data/sumner/horse-camel.cons" ] && cp -f "$data/sumner/horse-camel.cons" "$seeds/markers/"
cp -f docs/examples/*.json "$seeds/manifest/" 2>/dev/null || true
printf '{"jobs":[{"source":"a.glb","target":"b.obj","output":"c.glb","options":{"fps":30}}]}' > "$seeds/manifest/min.json"
# a small real correspondence file as the cache seed
if [ ! -f "$seeds/cache/samples.dtxcorr" ] && [ -x build/dtx ]; then
  build/dtx -q correspond samples/source.gltf samples/target.gltf --markers samples/markers.json \
    -o "$seeds/cache/samples.dtxcorr" || true
fi
status=0
declare -A smoke_runs=([gltf]=4000 [glb]=4000 [obj]=100000 [off]=50000 [ply]=50000 [stl]=50000 [markers]=100000 [manifest]=100000 [cache]=50000 [fbx]=5000)
for h in $only; do
  if [ "$seconds" = smoke ]; then
    limit=(-seed=1 -runs="${smoke_runs[$h]}")
    echo "fuzz_$h: ${smoke_runs[$h]} inputs, seed 1" >&2
  else
    limit=(-max_total_time="$seconds")
    echo "fuzz_$h: ${seconds}s" >&2
  fi
  ( cd build-fuzz/crashes && ASAN_OPTIONS=detect_leaks=0 "../fuzz/fuzz_$h" "${limit[@]}" -max_len=262144 \
      -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 "../../$seeds/$h" 2>&1 | grep -E 'stat::number_of_executed_units|ERROR|SUMMARY|Done' ) \
    || status=1
done
exit $status
