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

# One case's command in `cmd` (resumed if it has checkpoints); returns 1 if the
# case is done already (its run directory has a summary.json).
case_command() {
  local c=$1 dir="$out/$1"
  [[ -f $dir/summary.json ]] && return 1
  local start=--force
  if [[ -d $dir/checkpoints ]] && compgen -G "$dir/checkpoints/*.ckpt" >/dev/null; then
    start=--resume
  fi
  cmd=("$bin" run "examples/paper/$c.toml" --output "$dir" "$start")
}

if [[ $jobs == 1 ]]; then
  for c in "${cases[@]}"; do
    if case_command "$c"; then "${cmd[@]}"; else echo "paper-study: $c done already ($out/$c/summary.json)"; fi
  done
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
  # How many of a lane's cases are still to run.
  todo() {
    local c n=0
    for c in "$@"; do [[ -f $out/$c/summary.json ]] || n=$((n + 1)); done
    echo "$n"
  }
  # One lane: its cases in turn. A lane starts on one thread, or on two when the
  # other lane has nothing to run. When the other lane finishes first, the main
  # shell widens this one: it leaves $out/.widen-N and sends SIGTERM to the
  # running crushdem, which stops at its next equilibrium check with a
  # checkpoint (exit 143, at most check_interval steps lost); the lane resumes
  # the case, and runs its later cases, on two threads.
  lane() {
    local n=$1 threads=$2 c rc
    shift 2
    for c in "$@"; do
      # A finished case keeps its log (the run's history); only a run writes it.
      if ! case_command "$c"; then
        echo "paper-study: $c done already ($out/$c/summary.json)"
        continue
      fi
      echo "paper-study: $c started on $threads thread(s) ($out/$c.log)"
      while true; do
        [[ -f $out/.widen-$n ]] && { rm -f "$out/.widen-$n"; threads=2; }
        case_command "$c"
        # A resumed case appends to its log, so the earlier part's progress stays.
        echo "paper-study: $c started on $threads thread(s) $(date -u '+%F %T UTC')" >>"$out/$c.log"
        "${cmd[@]}" --threads "$threads" >>"$out/$c.log" 2>&1 &
        echo $! >"$out/.lane-$n.pid"
        rc=0
        wait $! || rc=$?
        rm -f "$out/.lane-$n.pid"
        if ((rc == 143)) && [[ -f $out/.widen-$n ]]; then
          echo "paper-study: $c moves to two threads (the other lane is done)"
          continue
        fi
        break
      done
      ((rc == 0)) || { echo "paper-study: $c failed (exit $rc): $out/$c.log" >&2; return 1; }
      echo "paper-study: $c finished"
    done
  }
  rm -f "$out"/.widen-1 "$out"/.widen-2
  t1=1 t2=1
  (($(todo "${lane2[@]}") == 0)) && t1=2
  (($(todo "${lane1[@]}") == 0)) && t2=2
  lane 1 "$t1" "${lane1[@]}" & pid1=$!
  lane 2 "$t2" "${lane2[@]}" & pid2=$!
  status=0
  # The first lane to finish widens the other, if that one is still running on one thread.
  wait -n "$pid1" "$pid2" || status=1
  if ! kill -0 "$pid1" 2>/dev/null; then other=2 other_pid=$pid2 other_t=$t2; else other=1 other_pid=$pid1 other_t=$t1; fi
  if ((other_t == 1)) && kill -0 "$other_pid" 2>/dev/null; then
    touch "$out/.widen-$other"
    [[ -f $out/.lane-$other.pid ]] && kill -TERM "$(cat "$out/.lane-$other.pid")" 2>/dev/null || true
  fi
  wait "$other_pid" || status=1
  rm -f "$out"/.widen-1 "$out"/.widen-2
  ((status == 0)) || exit 1
fi
if [[ ! -f $out/apollonian/summary.json ]]; then
  "$bin" apollonian --iterations 9 --out "$out/apollonian"
  "$bin" report "$out/apollonian"
fi
/usr/bin/python3 tools/paper_report.py "${dirs[@]}" --apollonian "$out/apollonian" --out "$out"
echo "paper-study: $out/paper_report.md"
