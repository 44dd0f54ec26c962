#!/usr/bin/env bash
# crushdem against YADE on the peers' settled clump bed, in one run.
#
#   bench/clumps-compare.sh [REPEAT] [STEPS] [CASE]
#     REPEAT  runs per engine, interleaved (default 3)
#     STEPS   steps per run (default 2000; the case's own is 10000, about 4 minutes of YADE each)
#     CASE    case name under ../shared/bench/peers/cases (default clumps-bed-5k), or
#             clumps-bed-10k: that bed tiled twice (bench/make-clumps-10k.py), or a case directory
#
# Needs YADE from Debian (`apt-get install yade`; installed here if missing).
# Each repetition runs YADE -j1 (the peers' run_yade_clumps.sh), then crushdem on
# 1 thread and on 2 threads (`crushdem bench-case`, the same physics: the case's
# rods, mass and inertia). Prints a markdown table of medians, the speed ratios
# in clump-steps/s, and the agreement of the final states (mean clump height,
# sub-sphere contacts, clump pairs in contact, wall contacts, kinetic energy).
# JSON lines go to $OUT (default a temporary directory).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
peers="$root/../shared/bench/peers"
repeat="${1:-3}"
steps="${2:-2000}"
case_name="${3:-clumps-bed-5k}"
bin="$root/build/release/src/cli/crushdem"
[[ -x $bin ]] || "$root/scripts/build.sh" release >/dev/null
if ! command -v yade >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq yade >/dev/null
fi
out="${OUT:-$(mktemp -d)}"
mkdir -p "$out"
results="$out/results.jsonl"
: >"$results"
echo "clumps-compare: results in $results ($(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
if [[ -d $case_name ]]; then
  case_dir="$(cd "$case_name" && pwd)"
elif [[ $case_name == clumps-bed-10k ]]; then
  case_dir="$out/cases/clumps-bed-10k"
  /usr/bin/python3 "$root/bench/make-clumps-10k.py" "$case_dir" >&2
else
  case_dir="$peers/cases/$case_name"
fi
for ((k = 0; k < repeat; k++)); do
  PEERBENCH_TMP="$out/tmp" "$peers/run_yade_clumps.sh" "$case_dir" "$steps" |
    /usr/bin/python3 -c "import json,sys; j=json.loads(sys.stdin.read()); j['threads']=1; print(json.dumps(j))" >>"$results"
  for threads in 1 2; do
    "$bin" bench-case "$case_dir" --threads "$threads" --steps "$steps" >>"$results"
  done
  echo "clumps-compare: run $((k + 1))/$repeat done" >&2
done

/usr/bin/python3 - "$results" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
def med(engine, threads, key):
    v = [r[key] for r in rows if r["engine"] == engine and r["threads"] == threads]
    return statistics.median(v), len(v)
yade, _ = med("yade", 1, "particle_steps_per_s")
print("| engine | threads | runs | clump-steps/s (median) | sub-sphere-steps/s | ratio to YADE -j1 | mean z [mm] | sub-sphere contacts | clump pairs | wall contacts | KE end [J] |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for engine, threads in (("yade", 1), ("crushdem", 1), ("crushdem", 2)):
    bs, n = med(engine, threads, "particle_steps_per_s")
    ss, _ = med(engine, threads, "sphere_steps_per_s")
    z, _ = med(engine, threads, "mean_z_end")
    c, _ = med(engine, threads, "contacts_end")
    bp, _ = med(engine, threads, "body_pair_contacts_end")
    w, _ = med(engine, threads, "wall_contacts_end")
    ke, _ = med(engine, threads, "kinetic_energy_end")
    print(f"| {engine} | {threads} | {n} | {bs:.3g} | {ss:.3g} | **{bs / yade:.2f}** | {1000 * z:.4f} | {c:.0f} | {bp:.0f} | {w:.0f} | {ke:.3g} |")
PY
