"""Report of bench/lammps/run.sh for one size, from the files in the work
folder: the static-force cross-check and the throughput of both programs.

usage: python3 report.py N STEPS REPEAT   (run in the work folder)
"""

import csv
import json
import math
import re
import sys

n, steps, repeat = map(int, sys.argv[1:4])
params = {
    line.split()[1]: line.split()[3]
    for line in open(f"tow_{n}.params")
    if line.startswith("variable")
}

# Force cross-check: the LAMMPS dump (sorted by id) against `towspread
# forces` (filament order, id = row + 1), same state, both at rest.
lines = open(f"check_{n}_lammps.dump").read().splitlines()
head = next(k for k, line in enumerate(lines) if line.startswith("ITEM: ATOMS"))
cols = lines[head].split()[2:]
rows = [dict(zip(cols, map(float, line.split()))) for line in lines[head + 1 :]]
tow = list(csv.DictReader(open(f"check_{n}_towspread.csv")))
assert len(rows) == len(tow) == n, (len(rows), len(tow), n)
assert [int(r["id"]) for r in rows] == list(range(1, n + 1))
mass = float(params["mass"])
dmass = max(abs(r["mass"] - mass) / mass for r in rows)
worst, worst_abs, fmax = 0.0, 0.0, 0.0
for r, t in zip(rows, tow):
    fx, fy = float(t["fx_total_n"]), float(t["fy_total_n"])
    d = math.hypot(r["fx"] - fx, r["fy"] - fy)
    f = math.hypot(fx, fy)
    fmax = max(fmax, f)
    worst = max(worst, d / f if f > 0 else (0.0 if d == 0 else math.inf))
    worst_abs = max(worst_abs, d)
print(
    f"N = {n}: force check (static forces, every particle): "
    f"max_i |dF_i|/|F_i| = {worst:.2e}, max_i |dF_i| / max_i |F_i| = {worst_abs / fmax:.2e}; "
    f"masses: max rel. diff {dmass:.1e}"
)


def lammps_run(path):
    """The timed (last) run of a LAMMPS log."""
    text = open(path).read()
    last = text[text.rindex("Loop time of") :]

    def share(section):
        return float(re.search(rf"^{section} .*\|\s*([0-9.]+)\s*$", last, re.M).group(1))

    return {
        "seconds": float(last.split()[3]),
        "rebuilds": int(re.search(r"Neighbor list builds = (\d+)", last).group(1)),
        "neighs": float(re.search(r"Ave neighs/atom = ([0-9.eE+-]+)", last).group(1)),
        "modify": share("Modify"),
        "pair": share("Pair"),
    }


lmp = [lammps_run(f"lammps_{n}_{r}.log") for r in range(1, repeat + 1)]
tws = [
    json.load(open(f"towspread_{n}_{r}.json"))["throughput"][0]
    for r in range(1, repeat + 1)
]
work = n * steps
best_l = work / min(r["seconds"] for r in lmp)
best_t = work / min(r["seconds"] for r in tws)
print(
    f"N = {n}: {steps} timed steps (after {max(1, steps // 10)} warm-up), best of {repeat}, "
    f"M particle-steps/s: LAMMPS {best_l / 1e6:.3f}, towspread {best_t / 1e6:.3f}; "
    f"ratio towspread/LAMMPS {best_t / best_l:.1f}"
)
every_l = " ".join(f"{work / r['seconds'] / 1e6:.3f}" for r in lmp)
every_t = " ".join(f"{r['particle_steps_per_second'] / 1e6:.3f}" for r in tws)
med_l = work / sorted(r["seconds"] for r in lmp)[repeat // 2]
med_t = work / sorted(r["seconds"] for r in tws)[repeat // 2]
print(
    f"         median: LAMMPS {med_l / 1e6:.3f}, towspread {med_t / 1e6:.3f}; "
    f"ratio {med_t / med_l:.1f}"
)
print(f"         every run: LAMMPS {every_l}; towspread {every_t}")
print(
    f"         same work: neighbour rebuilds LAMMPS {lmp[0]['rebuilds']}, "
    f"towspread {tws[0]['neighbour_rebuilds']}; pairs/particle LAMMPS {lmp[0]['neighs']:.4f}, "
    f"towspread {tws[0]['pairs_per_particle']:.4f}; LAMMPS time: Modify (fixes) "
    f"{lmp[0]['modify']:.0f} %, Pair {lmp[0]['pair']:.0f} %"
)
