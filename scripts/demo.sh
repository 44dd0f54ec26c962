#!/usr/bin/env bash
# The main job on its default input: install dependencies, build, generate the
# paper's Apollonian packing (9 iterations, 473,039 spheres) with its full
# contact graph, analyse it and write the report.
#   scripts/demo.sh [OUT_DIR]     (default: runs/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/demo}"
scripts/install-deps.sh
scripts/build.sh release
bin=build/release/src/cli/crushdem
mkdir -p "$out"
"$bin" apollonian --iterations 9 --out "$out/apollonian"
"$bin" report "$out/apollonian"
echo "demo: report written to $out/apollonian/report.md"
