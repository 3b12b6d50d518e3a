#!/usr/bin/env bash
# Run a command inside a private network namespace that has only loopback, with DDS discovery confined to
# localhost, a ROS domain id of its own and ROS logs in a temporary folder. Every process here that speaks ROS
# goes through this script (tests, benchmarks, the graph).
#   scripts/netns_exec.sh COMMAND [ARGS...]
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv="${CRYOCOOLER_VENV:-$root/.venv}"
if [ "${CRYOCOOLER_IN_NETNS:-}" != "1" ]; then
  exec unshare --net -- env CRYOCOOLER_IN_NETNS=1 bash "$0" "$@"
fi
ip link set lo up
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
logdir=$(mktemp -d -t cryocooler-roslog.XXXXXX)
export ROS_LOG_DIR="$logdir"
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$venv/bin:$PATH"
export PYTHONUNBUFFERED=1
set +e
"$@"
status=$?
set -e
rm -rf "$logdir"
exit $status
