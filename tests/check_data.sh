#!/usr/bin/env bash
# ctest "tests: data carried in the repository": the tests and samples read only what the
# repository carries. Fails when a file under tests/ or samples/ refers to the asset store
# outside the repository, or when a tests/data folder lacks the README.md giving origin and terms.
set -uo pipefail
root="${1:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}"
cd "$root" || exit 2
status=0
# every text file except this one and the npm packages (third-party code)
hits=$(grep -rIn -E 'shared/+data|\.\./+shared|DTX_SHARED_DATA' tests samples \
         --exclude-dir=node_modules | grep -v '^tests/check_data\.sh:')
if [ -n "$hits" ]; then
  echo "error: these lines refer to data outside the repository; copy the file into tests/data/ and use DTX_TEST_DATA:" >&2
  echo "$hits" >&2
  status=1
fi
[ -d tests/data ] || { echo "error: tests/data is missing" >&2; exit 1; }
for f in tests/data/*; do
  if [ -d "$f" ]; then
    [ -s "$f/README.md" ] || { echo "error: $f has no README.md giving the files' origin and terms" >&2; status=1; }
  elif [ "$f" != tests/data/README.md ]; then
    echo "error: $f: put test data in a tests/data/<folder>/ with its README.md" >&2; status=1
  fi
done
[ $status = 0 ] && echo "tests/ and samples/ read only data carried in the repository"
exit $status
