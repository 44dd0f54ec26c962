#!/usr/bin/env bash
# crushdem against LIGGGHTS on the peers' settled-bed cases, in one run.
#
#   bench/peers-compare.sh [REPEAT] [STEPS] [CASES...]
#     REPEAT  runs per engine and case, interleaved (default 3)
#     STEPS   steps per run (default: the case's own, 10000)
#     CASES   case names under ../shared/bench/peers/cases (default: the three beds)
#
# Needs LIGGGHTS from Debian (`apt-get install liggghts`; installed here if
# missing). For each case and repetition it runs, one after the other:
# LIGGGHTS on one core (the peers' own driver), crushdem on 1 thread, crushdem on
# 2 threads. It prints a markdown table with the medians, the speed ratios, and
# the agreement of the final states (mean sphere height, static floor force
# sum over floor contacts of k_n * overlap, contacts), computed by the same
# script from both engines' final states. Everything goes to $OUT (default
# a temporary directory) as JSON lines.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
peers="$root/../shared/bench/peers"
repeat="${1:-3}"
steps="${2:-}"
shift $(( $# > 2 ? 2 : $# )) || true
cases=("$@")
if ((${#cases[@]} == 0)); then cases=(bed-mono-20k bed-poly4-20k bed-poly20-20k); fi
bin="$root/build/release/src/cli/crushdem"
[[ -x $bin ]] || "$root/scripts/build.sh" release >/dev/null
if ! command -v liggghts >/dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq liggghts >/dev/null
fi
out="${OUT:-$(mktemp -d)}"
mkdir -p "$out"
results="$out/results.jsonl"
: >"$results"
echo "peers-compare: results in $results ($(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg))" >&2

for c in "${cases[@]}"; do
  case_dir="$out/cases/$c"
  mkdir -p "$out/cases"
  rm -rf "$case_dir"
  cp -r "$peers/cases/$c" "$case_dir"
  for ((k = 0; k < repeat; k++)); do
    # LIGGGHTS, serial, through the peers' driver; keep its final state.
    tmp="$out/tmp/$c-$k"
    mkdir -p "$tmp"
    PEERBENCH_TMP="$tmp" KEEP=1 "$peers/run_liggghts.sh" "$case_dir" $steps >"$tmp/liggghts.json"
    final=$(find "$tmp" -name final.csv | head -1)
    /usr/bin/python3 - "$tmp/liggghts.json" "$final" "$case_dir" "$results" <<'PY'
import json, sys
j = json.load(open(sys.argv[1])); j["final_csv"] = sys.argv[2]; j["threads"] = 1
open(sys.argv[4], "a").write(json.dumps(j) + "\n")
PY
    for threads in 1 2; do
      final="$tmp/crushdem-t$threads.csv"
      "$bin" bench-case "$case_dir" --threads "$threads" ${steps:+--steps $steps} --final "$final" |
        /usr/bin/python3 -c "import json,sys; j=json.loads(sys.stdin.read()); j['final_csv']='$final'; print(json.dumps(j))" >>"$results"
    done
    echo "peers-compare: $c run $((k + 1))/$repeat done" >&2
  done
done

/usr/bin/python3 - "$results" "$peers" <<'PY'
import json, math, os, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
peers = sys.argv[2]

def final_state(path, case):
    kn = case["contact"]["kn"]
    zs, floor = [], 0.0
    with open(path) as f:
        next(f)
        for line in f:
            x, y, z, r = (float(v) for v in line.split(",")[:4])
            zs.append(z)
            if z < r:
                floor += kn * (r - z)
    return sum(zs) / len(zs), floor

print("| case | engine | threads | runs | particle-steps/s (median) | ratio to LIGGGHTS | mean z [mm] | floor force [N] | contacts end |")
print("|---|---|---|---|---|---|---|---|---|")
summary = {}
for case_name in dict.fromkeys(r["case"] for r in rows):
    case = json.load(open(os.path.join(peers, "cases", case_name, "case.json")))
    groups = {}
    for r in rows:
        if r["case"] == case_name:
            groups.setdefault((r["engine"], r.get("threads", 1)), []).append(r)
    base = statistics.median(r["particle_steps_per_s"] for r in groups[("liggghts", 1)])
    ref = None
    for (engine, threads), rs in groups.items():
        rate = statistics.median(r["particle_steps_per_s"] for r in rs)
        mz, ff = final_state(rs[0]["final_csv"], case)
        if engine == "liggghts":
            ref = (mz, ff)
        summary[(case_name, engine, threads)] = (rate, mz, ff)
        print(f"| {case_name} | {engine} | {threads} | {len(rs)} | {rate:.3g} | {rate / base:.2f} | "
              f"{mz * 1e3:.4f} | {ff:.4f} | {rs[0]['contacts_end']} |")
    for (c, engine, threads), (rate, mz, ff) in list(summary.items()):
        if c == case_name and engine == "crushdem":
            print(f"<!-- {c} crushdem t{threads}: mean z differs by {100 * (mz / ref[0] - 1):+.4f} %, "
                  f"floor force by {100 * (ff / ref[1] - 1):+.3f} % -->")
mono = summary.get(("bed-mono-20k", "crushdem", 1))
poly = summary.get(("bed-poly20-20k", "crushdem", 1))
if mono and poly:
    print(f"\ncost per particle-step, size ratio 20 / size ratio 1 (crushdem, 1 thread): {mono[0] / poly[0]:.2f}")
PY
