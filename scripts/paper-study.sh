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
# second thread, two runs 2x). Each case's output is appended to OUT_DIR/CASE.log.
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

# One case: skipped if done, resumed if it has checkpoints; further arguments go to crushdem run.
run_case() {
  local c=$1 dir="$out/$1"
  shift
  if [[ -f $dir/summary.json ]]; then
    echo "paper-study: $c done already ($dir/summary.json)"
    return 0
  fi
  local start=(--force)
  if [[ -d $dir/checkpoints ]] && compgen -G "$dir/checkpoints/*.ckpt" >/dev/null; then
    start=(--resume)
  fi
  "$bin" run "examples/paper/$c.toml" --output "$dir" "${start[@]}" "$@"
}

if [[ $jobs == 1 ]]; then
  for c in "${cases[@]}"; do run_case "$c"; done
else
  lane1=() lane2=()
  for c in "${cases[@]}"; do
    if [[ $c == clumps-D-800 ]]; then
      lane1+=("$c")
    elif [[ " ${cases[*]} " == *" clumps-D-800 "* ]]; then
      lane2+=("$c")
    elif (( ${#lane1[@]} <= ${#lane2[@]} )); then
      lane1+=("$c")
    else
      lane2+=("$c")
    fi
  done
  lane() {
    local c
    for c in "$@"; do
      # A finished case keeps its log (the run's history); only a run writes it.
      if [[ -f $out/$c/summary.json ]]; then
        echo "paper-study: $c done already ($out/$c/summary.json)"
        continue
      fi
      # A resumed case appends to its log, so the earlier part's progress stays.
      echo "paper-study: $c started ($out/$c.log)"
      echo "paper-study: $c started $(date -u '+%F %T UTC')" >>"$out/$c.log"
      run_case "$c" --threads 1 >>"$out/$c.log" 2>&1 || { echo "paper-study: $c failed: $out/$c.log" >&2; return 1; }
      echo "paper-study: $c finished"
    done
  }
  lane "${lane1[@]}" & pid1=$!
  lane "${lane2[@]}" & pid2=$!
  status=0
  wait "$pid1" || status=1
  wait "$pid2" || status=1
  ((status == 0)) || exit 1
fi
if [[ ! -f $out/apollonian/summary.json ]]; then
  "$bin" apollonian --iterations 9 --out "$out/apollonian"
  "$bin" report "$out/apollonian"
fi
/usr/bin/python3 tools/paper_report.py "${dirs[@]}" --apollonian "$out/apollonian" --out "$out"
echo "paper-study: $out/paper_report.md"
