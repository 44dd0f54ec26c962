#!/usr/bin/env python3
"""Write a particle CSV (x,y,z,r in metres) for `crushdem run`: spheres on a
jittered cubic lattice in the box [0, nx*a] x [0, ny*a] x [0, nz*a], filled
layer by layer from the bottom, with no overlaps by construction (the lattice
spacing a exceeds the largest diameter plus twice the largest jitter
displacement, 2*sqrt(3)*jitter).

    python3 tools/make_bed.py --count 500 --out examples/data/bed-500.csv

Deterministic for a given --seed (Python's random.Random)."""
import argparse
import math
import random


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=500, help="number of spheres")
    ap.add_argument("--nx", type=int, default=8, help="lattice sites along x")
    ap.add_argument("--ny", type=int, default=8, help="lattice sites along y")
    ap.add_argument("--radius", type=float, default=1.0e-3, help="mean radius [m]")
    ap.add_argument("--spread", type=float, default=0.1, help="radii uniform in mean*(1 +- spread)")
    ap.add_argument("--spacing", type=float, default=2.8e-3, help="lattice spacing a [m]")
    ap.add_argument("--jitter", type=float, default=0.15e-3, help="max displacement per axis [m]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    r_max = a.radius * (1 + a.spread)
    if a.spacing <= 2 * r_max + 2 * math.sqrt(3) * a.jitter:
        raise SystemExit("spacing too small: spheres could overlap")
    rng = random.Random(a.seed)
    rows = []
    per_layer = a.nx * a.ny
    for k in range(a.count):
        layer, rest = divmod(k, per_layer)
        iy, ix = divmod(rest, a.nx)
        centre = [(ix + 0.5) * a.spacing, (iy + 0.5) * a.spacing, (layer + 0.5) * a.spacing]
        x, y, z = (c + rng.uniform(-a.jitter, a.jitter) for c in centre)
        r = a.radius * (1 + rng.uniform(-a.spread, a.spread))
        rows.append((x, y, z, r))
    with open(a.out, "w") as f:
        f.write(f"# {a.count} spheres, jittered lattice a = {a.spacing} m, seed {a.seed} (tools/make_bed.py)\n")
        f.write("x,y,z,r\n")
        for row in rows:
            f.write(",".join(f"{v:.9e}" for v in row) + "\n")


if __name__ == "__main__":
    main()
