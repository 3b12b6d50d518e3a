#!/usr/bin/env bash
# README command (2): install what is missing, lint, then run the whole test suite inside a private
# loopback-only network namespace.  Extra arguments go to pytest (e.g. -k plant, -m "not ros").
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${CRYOCOOLER_VENV:-$root/.venv}"
cd "$root"
bash scripts/setup_env.sh
echo "test: ruff check" >&2
"$venv/bin/ruff" check .
echo "test: pytest (private network namespace)" >&2
set +e
bash scripts/netns_exec.sh "$venv/bin/pytest" -p no:cacheprovider "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "test: pytest collected no tests" >&2
  exit 1
fi
exit "$status"
