#!/usr/bin/env bash
# Whole-run benchmark of `crushdem apollonian`: the paper's 9 iterations with the
# full contact graph, repeated, reporting the median generation time, spheres/s
# and peak memory; then one 11-iteration run (must complete).
#   bench/apollonian-run.sh [REPEATS]   (default 5; uses build/release)
set -euo pipefail
cd "$(dirname "$0")/.."
repeats="${1:-5}"
bin=build/release/src/cli/crushdem
[[ -x $bin ]] || scripts/build.sh release >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for threads in 1 2; do
  for ((i = 0; i < repeats; i++)); do
    "$bin" apollonian --iterations 9 --threads "$threads" --no-vtk --out "$tmp/r$i" >/dev/null
    cp "$tmp/r$i/summary.json" "$tmp/t${threads}_$i.json"
    rm -rf "$tmp/r$i"
  done
done
"$bin" apollonian --iterations 11 --threads 2 --no-vtk --out "$tmp/it11" >/dev/null
/usr/bin/python3 - "$tmp" "$repeats" <<'PY'
import json, statistics, sys, glob, os
tmp, repeats = sys.argv[1], int(sys.argv[2])
for threads in (1, 2):
    runs = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(tmp, f"t{threads}_*.json")))]
    gen = statistics.median(r["generation_s"] for r in runs)
    wall = statistics.median(r["wall_s"] for r in runs)
    mem = max(r["peak_memory_mib"] for r in runs)
    n = runs[0]["spheres"]
    print(f"9 iterations, {threads} thread(s): {n} spheres, {runs[0]['contacts']} contacts; "
          f"generation median {gen:.3f} s over {len(runs)} runs "
          f"(min {min(r['generation_s'] for r in runs):.3f}, max {max(r['generation_s'] for r in runs):.3f}); "
          f"{n / gen:,.0f} spheres/s; whole run incl. analysis and CSV output {wall:.2f} s; peak {mem:.0f} MiB")
r = json.load(open(os.path.join(tmp, "it11", "summary.json")))
print(f"11 iterations, 2 threads: {r['spheres']} spheres, {r['contacts']} contacts; generation {r['generation_s']:.2f} s, "
      f"whole run {r['wall_s']:.2f} s; peak {r['peak_memory_mib']:.0f} MiB")
PY
