#!/usr/bin/env python3
"""How far the relaxer moves each shipped case (docs/relaxers.md).

Runs every distinct variant of the shipped cases (a sweep's values one by
one; a value that repeats another case's variant is left out) as an ensemble of
SEEDS seeds under FIRE, FIRE + 1 tension cycle, damped dynamics and
`auto`, and prints the table of mean ± sd spreads per height in Markdown.

    cargo build --release
    python3 bench/relaxer_table.py run fire fire_c1 damped auto
    python3 bench/relaxer_table.py table > table.md

Environment: TOWSPREAD (the binary, default target/release/towspread),
OUT (the folder of the ensembles, default out/relaxer_table), SEEDS
(default 8). A method given as `damped_c1:LABEL,LABEL` runs only those
variants. Finished ensembles are kept: a second call runs what is
missing. Each run gets RAYON_NUM_THREADS from the environment.
"""

import csv
import os
import pathlib
import re
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
CASES = ROOT / "cases"
BIN = os.environ.get("TOWSPREAD", str(ROOT / "target/release/towspread"))
OUT = pathlib.Path(os.environ.get("OUT", ROOT / "out/relaxer_table"))
SEEDS = int(os.environ.get("SEEDS", "8"))

# (label, case file stem, swept key, its value in TOML); key None: the file.
VARIANTS = [
    ("default", "default", None, None),
    ("fig4_16 N=1000", "fig4_16_particles", "model.particles", "1000"),
    ("fig4_17 L_e=0", "fig4_17_strain", "model.extra_length_mm", "0"),
    ("fig4_17 L_e=300", "fig4_17_strain", "model.extra_length_mm", "300"),
    ("fig4_19 bundle", "fig4_19_bundle_clamp", None, None),
    ("fig4_21 randomized", "fig4_21_randomized_clamp", None, None),
]
VARIANTS += [
    (f"fig4_22 twist={t}", "fig4_22_twist", "model.twist_deg", str(t))
    for t in (0, 30, 60, 90, 120, 150, 180)
]
VARIANTS += [
    (f"fig4_23 {d}", "fig4_23_distributions", "tow.distribution", f'"{d}"')
    for d in ("normal", "equivalent_bidisperse", "bidisperse")
]
VARIANTS += [
    (f"fig4_24 s={s}", "fig4_24_cohesion", "model.cohesion", str(s))
    for s in (0, 1, 2, 3, 4, 5)
]
VARIANTS += [
    (f"fig4_25 mu={m}", "fig4_25_friction", "model.wall_friction", str(m))
    for m in (0, 0.1)
]
VARIANTS += [
    (f"zc35 final L_e={l}", "table4_3_final_zc35", "model.extra_length_mm", str(l))
    for l in (0, 300)
]
VARIANTS += [
    (f"zc96 final L_e={l}", "table4_3_final_zc96", "model.extra_length_mm", str(l))
    for l in (0, 300)
]
VARIANTS += [
    ("sized", "table4_3_sized", None, None),
    ("zc_const z_c=35", "zc_constant_tension", "setup.clamp_distance_mm", "35"),
    ("zc_strain z_c=35", "zc_strain_tension", "setup.clamp_distance_mm", "35"),
]
# Where auto picks damped dynamics (cohesion or bar friction): its
# ensemble is the damped one, bit for bit, so `run auto` skips them.
AUTO_DAMPED = {
    "fig4_24 s=1", "fig4_24 s=2", "fig4_24 s=3", "fig4_24 s=4", "fig4_24 s=5",
    "fig4_25 mu=0.1", "sized",
}
METHODS = {
    "fire": ['solver.method="fire"'],
    "fire_c1": ['solver.method="fire"', "protocol.cycles=1"],
    "auto": ['solver.method="auto"'],
    "damped": ['solver.method="damped"'],
    "damped_c1": ['solver.method="damped"', "protocol.cycles=1"],
}
COLUMNS = [("fire", "FIRE"), ("fire_c1", "FIRE + 1 cycle"),
           ("damped", "damped"), ("damped_c1", "damped + 1 cycle")]


def slug(s):
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", s)


def without_sweep(text):
    """The case text without its [sweep] table."""
    out, skip = [], False
    for line in text.splitlines():
        if re.match(r"^\s*\[sweep\]", line):
            skip = True
            continue
        if skip and re.match(r"^\s*\[", line):
            skip = False
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


def folder(label, method):
    return OUT / f"{slug(label)}__{method}"


def run_one(label, stem, key, value, method):
    d = folder(label, method)
    if (d / "ensemble.csv").exists():
        return
    src = (CASES / f"{stem}.toml").read_text()
    case = OUT / "cases" / f"{slug(label)}.toml"
    case.parent.mkdir(parents=True, exist_ok=True)
    case.write_text(without_sweep(src) if key else src)
    args = [BIN, "run", str(case), "--seeds", str(SEEDS), "--quiet", "--out", str(d)]
    if key:
        args += ["--set", f"{key}={value}"]
    for s in METHODS[method]:
        args += ["--set", s]
    t = time.time()
    r = subprocess.run(args, capture_output=True, text=True)
    wall = time.time() - t
    print(f"{label} | {method} | exit {r.returncode} | {wall:.1f} s", flush=True)
    if r.returncode:
        print(r.stderr[-2000:], file=sys.stderr)
    if d.exists():
        (d / "wall_s.txt").write_text(f"{wall:.1f}\n")


def run(methods):
    for m in methods:
        only = None
        if ":" in m:
            m, names = m.split(":", 1)
            only = set(names.split(","))
        for v in VARIANTS:
            if only is not None and v[0] not in only:
                continue
            if m == "auto" and v[0] in AUTO_DAMPED and only is None:
                continue
            run_one(*v, m)


def load(label, method):
    p = folder(label, method) / "ensemble.csv"
    return list(csv.DictReader(open(p))) if p.exists() else None


def cell(r):
    if r is None:
        return "–"
    s = f"{float(r['spread_mean_mm']):.3f} ± {float(r['spread_sd_mm']):.3f}"
    if int(r["members"]) < SEEDS:
        s += f" ({r['members']} of {SEEDS} members)"
    if int(r["converged"]) < int(r["members"]):
        s += f" ({r['converged']}/{r['members']} conv.)"
    return s


def table():
    head = ["case", "h mm", "auto picks"] + [c for _, c in COLUMNS] + ["damped / FIRE − 1"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for label, *_ in VARIANTS:
        data = {m: load(label, m) for m, _ in COLUMNS}
        heights = next((d for d in data.values() if d), None)
        if heights is None:
            continue
        for k, h in enumerate(heights):
            at = {m: (d[k] if d and k < len(d) else None) for m, d in data.items()}
            f, d = at["fire"], at["damped"]
            gap = (f"{100 * (float(d['spread_mean_mm']) / float(f['spread_mean_mm']) - 1):+.1f} %"
                   if f and d else "–")
            first = k == 0
            auto = ("damped" if label in AUTO_DAMPED else "FIRE") if first else ""
            row = [label if first else "", f"{float(h['h_mm']):g}", auto]
            row += [cell(at[m]) for m, _ in COLUMNS] + [gap]
            print("| " + " | ".join(row) + " |")
    # auto's ensembles must be those of the relaxer it picks, bit for bit.
    checked = [(v[0], load(v[0], "auto"),
                load(v[0], "damped" if v[0] in AUTO_DAMPED else "fire")) for v in VARIANTS]
    checked = [(l, a == r) for l, a, r in checked if a and r]
    bad = [l for l, same in checked if not same]
    print(f"\nauto against the relaxer it picks: {len(checked)} variants compared, "
          f"{'all identical' if not bad else 'different: ' + ', '.join(bad)}")


if __name__ == "__main__":
    if len(sys.argv) >= 2 and sys.argv[1] == "run":
        run(sys.argv[2:] or [m for m, _ in COLUMNS] + ["auto"])
    elif len(sys.argv) == 2 and sys.argv[1] == "table":
        table()
    else:
        print(__doc__)
        sys.exit(2)
