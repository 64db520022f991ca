#!/usr/bin/env bash
# The main job: set up the environment if needed, then run the paper reproduction.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
cd "$ROOT"
exec nnsmc reproduce --overwrite "$@"
