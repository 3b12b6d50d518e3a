#!/usr/bin/env bash
# README command (1): install what is missing, then run the full graph on the default scenario (simulated time)
# inside a private loopback-only network namespace. Arguments go to `cryocooler run` (e.g. a scenario file).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${CRYOCOOLER_VENV:-$root/.venv}"
cd "$root"
bash scripts/setup_env.sh
exec bash scripts/netns_exec.sh "$venv/bin/cryocooler" run "$@"
