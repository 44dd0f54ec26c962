#!/usr/bin/env bash
# The full study of de Bono & McDowell (issue: paper end to end): every
# 800-particle case of examples/paper/ (spheres, clumps A, B, C and the D
# cycle), each compressed 1 -> 100 MPa in the triaxial cell, then the
# Apollonian packing, then one report comparing them with the paper
# (tools/paper_report.py: Figs. 4-7 and 9, the comparison table).
#
#   scripts/paper-study.sh [OUT_DIR] [CASE ...]   (default runs/paper, every 800 case)
#   JOBS=2 scripts/paper-study.sh ...             (two cases at a time, one thread each)
#
# JOBS=2: two lanes of one thread each (crushdem run --threads 1): clumps-D-800,
# the long pole, alone in one lane, the other cases one after another in the
# other (with no D, the cases alternate between the lanes). On two cores that
# beats one case at a time on two threads (clump runs gain ~1.6x from the
# second thread, two runs 2x). When one lane is done, the other's running case
# stops at a checkpoint and resumes on two threads. Each case's output is
# appended to OUT_DIR/CASE.log.
#
# Resumable: a case whose run directory has a summary.json is skipped; one with
# checkpoints continues from its last (crushdem run --resume). The large sample
# (examples/paper/spheres-6000.toml) is opt-in: name it as a CASE.
# Wall time: docs/paper.md (the crushing model does not validate yet:
# docs/validation.md, so some cases cascade and take hours).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/paper}"
shift $(( $# > 0 ? 1 : 0 ))
cases=("$@")
if ((${#cases[@]} == 0)); then
  cases=(spheres-800 clumps-A-800 clumps-B-800 clumps-C-800 clumps-D-800)
fi
for c in "${cases[@]}"; do
  config="examples/paper/$c.toml"
  [[ -f $config ]] || { echo "paper-study: no case $c ($config missing; the cases: $(ls examples/paper | sed 's/\.toml//' | tr '\n' ' '))" >&2; exit 2; }
done
jobs="${JOBS:-1}"
[[ $jobs == 1 || $jobs == 2 ]] || { echo "paper-study: JOBS=$jobs: 1 or 2 allowed" >&2; exit 2; }
scripts/install-deps.sh
scripts/build.sh release
bin=build/release/src/cli/crushdem
mkdir -p "$out"
dirs=()
for c in "${cases[@]}"; do dirs+=("$out/$c"); done

# shellcheck source=scripts/lib/study-lanes.sh
source scripts/lib/study-lanes.sh
study_run_cases "$out" "$bin" "$jobs" "${cases[@]}" || exit 1
if [[ ! -f $out/apollonian/summary.json ]]; then
  "$bin" apollonian --iterations 9 --out "$out/apollonian"
  "$bin" report "$out/apollonian"
fi
/usr/bin/python3 tools/paper_report.py "${dirs[@]}" --apollonian "$out/apollonian" --out "$out"
echo "paper-study: $out/paper_report.md"
