#!/usr/bin/env python3
"""Tile the peers' settled clump bed (clumps-bed-5k, 80 x 80 mm) twice along x into a
10,000-clump bed of 160 x 80 mm, for the clump benchmark the issue names.

    /usr/bin/python3 bench/make-clumps-10k.py OUT_DIR

The copy is shifted by the box width; the wall between the two copies is dropped (both
copies were settled against it, so sub-spheres across the seam at most touch). case.json
keeps the peers' format (demcase-clumps-1): bodies, spheres, walls and box are updated,
everything else (physics, dt, mass, inertia) is the original's. Both crushdem bench-case
and the peers' run_yade_clumps.sh read the result.
"""
import json
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
src = os.path.join(here, "..", "..", "shared", "bench", "peers", "cases", "clumps-bed-5k")
out = sys.argv[1] if len(sys.argv) > 1 else sys.exit("usage: make-clumps-10k.py OUT_DIR")
case = json.load(open(os.path.join(src, "case.json")))
width = case["box"]["hi"][0] - case["box"]["lo"][0]
rows = []
with open(os.path.join(src, "clumps.csv")) as f:
    header = next(f).strip()
    for line in f:
        if line.strip():
            b, x, y, z, r = line.strip().split(",")
            rows.append((int(b), float(x), float(y), float(z), float(r)))
n = case["bodies"]
os.makedirs(out, exist_ok=True)
with open(os.path.join(out, "clumps.csv"), "w") as f:
    f.write(header + "\n")
    for shift in (0, 1):
        for b, x, y, z, r in rows:
            f.write("%d,%.12e,%.12e,%.12e,%.12e\n" % (b + shift * n, x + shift * width, y, z, r))
case["bodies"] = 2 * n
case["spheres"] = 2 * case["spheres"]
case["box"]["hi"][0] = case["box"]["lo"][0] + 2 * width
for wall in case["walls"]:
    if wall["normal"] == [-1, 0, 0]:
        wall["point"][0] = case["box"]["hi"][0]
case["settled_from"]["tiled"] = "clumps-bed-5k twice along x by bench/make-clumps-10k.py (seam wall dropped)"
json.dump(case, open(os.path.join(out, "case.json"), "w"), indent=1)
print("wrote %s: %d clumps, box %.3f x %.3f m" % (out, 2 * n, 2 * width, case["box"]["hi"][1]))
