#!/usr/bin/env bash
# Installs what dtx needs on Debian 12 (run as root); quick when already set up.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pkgs=(build-essential cmake ccache pkg-config libtinygltf-dev libeigen3-dev libdraco-dev
      libopenmesh-dev libcli11-dev catch2 libsuitesparse-dev libopenblas-dev nlohmann-json3-dev
      libnanoflann-dev libxxhash-dev libcpp-httplib-dev chromium libassimp-dev zlib1g-dev libpng-dev clang libclang-rt-14-dev python3 python3-jsonschema python3-yaml
      nodejs npm)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# nodejs/npm may come from elsewhere on a prepared image; only require the commands.
if command -v node >/dev/null && command -v npm >/dev/null; then
  missing=("${missing[@]/nodejs}"); missing=("${missing[@]/npm}")
fi
read -r -a missing <<< "${missing[*]:-}"
if [ ${#missing[@]} -gt 0 ]; then
  echo "deps: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
if [ "${DTX_NO_NPM:-0}" != 1 ] && [ ! -d "$here/tests/js/node_modules/gltf-validator" -o ! -d "$here/tests/js/node_modules/three" -o ! -d "$here/tests/js/node_modules/puppeteer-core" ]; then
  echo "deps: installing npm packages for tests/js" >&2
  (cd "$here/tests/js" && npm install --no-audit --no-fund --no-package-lock --loglevel=error >/dev/null)
fi
