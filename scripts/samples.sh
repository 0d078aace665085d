#!/usr/bin/env bash
# The README's main command: installs what is missing, builds, retargets the
# sample source animation onto the sample target and renders a preview sheet.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
DTX_NO_NPM=1 "$here/scripts/deps.sh"
"$here/scripts/build.sh" >/dev/null
cd "$here/samples"
mkdir -p out
dtx="$here/build/dtx"
"$dtx" retarget source.gltf target.gltf --markers markers.json -o out/target-wave.glb \
  --report out/retarget-report.json
"$dtx" preview out/target-wave.glb --source source.gltf -o out/preview.png
echo "wrote samples/out/target-wave.glb, samples/out/preview.png, samples/out/retarget-report.json"
