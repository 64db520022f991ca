#!/usr/bin/env bash
# The test suite: set up the environment if needed, then run pytest (slow tests included) on every core.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
# The HTML report's browser test (tests/test_html_report.py) opens the page in Debian's chromium.
if ! command -v chromium >/dev/null 2>&1; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
    echo "test: installing chromium for the browser test" >&2
    $SUDO apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium >&2
  else
    echo "test: warning: no chromium and no apt-get; the browser test fails under CI=true, is skipped otherwise" >&2
  fi
fi
cd "$ROOT"
# One worker per core (NNSMC_TEST_WORKERS overrides; 0 runs in this process); each test file stays on one
# worker (--dist loadfile), so a module's fixtures are built once.
exec python -m pytest -n "${NNSMC_TEST_WORKERS:-auto}" --dist loadfile "$@"
