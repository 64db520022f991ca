#!/usr/bin/env bash
# The test suite: set up the environment if needed, then run pytest (slow tests included).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
cd "$ROOT"
exec python -m pytest "$@"
