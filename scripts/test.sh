#!/usr/bin/env bash
# The whole test suite: install dependencies, build with warnings as errors, run ctest.
# This is the README's test command and what .ci/run calls.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh ci
ctest --preset ci -j "$(nproc)" "$@"
