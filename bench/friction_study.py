#!/usr/bin/env python3
"""Spread against Cundall–Strack friction on the final model (docs/validation.md).

The final model of table 4.3 (z_c = 96.2 mm, L_e = 0) at h = 10 and 20 mm
as ensembles of SEEDS seeds under FIRE: μ = 0.05, 0.1, 0.2, 0.4 between
filaments only, on the bar only and both, static and (with bar friction)
sliding at SLIDE mm/s; the frictionless model; one variant at half the
time step; then under damped dynamics (what `auto` runs with friction,
SEEDS_DAMPED seeds): the frictionless model, μ = 0.2 on both static and
sliding, and the thesis's bar friction μ = 0.1.

    cargo build --release
    python3 bench/friction_study.py run
    python3 bench/friction_study.py table > table.md

Environment: TOWSPREAD (the binary), OUT (default out/friction_study),
SEEDS (default 8), SEEDS_DAMPED (default 4), SLIDE (default 100).
Finished ensembles are kept.
"""

import csv
import os
import pathlib
import re
import subprocess
import sys
import time

from relaxer_table import without_sweep

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = os.environ.get("TOWSPREAD", str(ROOT / "target/release/towspread"))
OUT = pathlib.Path(os.environ.get("OUT", ROOT / "out/friction_study"))
SEEDS = int(os.environ.get("SEEDS", "8"))
SEEDS_DAMPED = int(os.environ.get("SEEDS_DAMPED", "4"))
SLIDE = os.environ.get("SLIDE", "100")
BASE = ["setup.heights_mm=[10,20]", "model.extra_length_mm=0"]
MUS = ["0.05", "0.1", "0.2", "0.4"]


FIRE = ["solver.method=fire"]
DAMPED = ["solver.method=damped"]


def variants():
    """(label, --set overrides); the damped ones end in "damped"."""
    for label, sets in fire_variants():
        yield label, FIRE + sets
    yield "frictionless damped", DAMPED
    both = ["model.friction=0.2", "model.bar_friction=0.2"]
    yield "both mu=0.2 damped", DAMPED + both
    yield "both mu=0.2 sliding damped", DAMPED + both + [
        f"protocol.slide_speed_mm_per_s={SLIDE}"
    ]
    yield "thesis bar friction mu=0.1 damped", DAMPED + ["model.wall_friction=0.1"]


def fire_variants():
    yield "frictionless", []
    for mu in MUS:
        yield f"filaments mu={mu}", [f"model.friction={mu}"]
    for mu in MUS:
        yield f"bar mu={mu}", [f"model.bar_friction={mu}"]
        yield f"bar mu={mu} sliding", [
            f"model.bar_friction={mu}",
            f"protocol.slide_speed_mm_per_s={SLIDE}",
        ]
    for mu in MUS:
        both = [f"model.friction={mu}", f"model.bar_friction={mu}"]
        yield f"both mu={mu}", both
        yield f"both mu={mu} sliding", both + [f"protocol.slide_speed_mm_per_s={SLIDE}"]
    yield "both mu=0.2 half time step", [
        "model.friction=0.2",
        "model.bar_friction=0.2",
        "solver.time_step_fraction=0.01",
    ]


def slug(s):
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", s)


def case_file():
    """The final model's case without its sweep."""
    text = (ROOT / "cases/table4_3_final_zc96.toml").read_text()
    path = OUT / "final_zc96.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(without_sweep(text))
    return path


def run():
    case = case_file()
    for label, sets in variants():
        d = OUT / slug(label)
        if (d / "ensemble.csv").exists():
            continue
        seeds = SEEDS_DAMPED if label.endswith("damped") else SEEDS
        args = [BIN, "run", str(case), "--seeds", str(seeds), "--quiet", "--out", str(d)]
        for s in BASE + sets:
            args += ["--set", s]
        t = time.time()
        r = subprocess.run(args, capture_output=True, text=True)
        wall = time.time() - t
        print(f"{label} | exit {r.returncode} | {wall:.1f} s", flush=True)
        if r.returncode:
            print(r.stderr[-2000:], file=sys.stderr)
        if d.exists():
            (d / "wall_s.txt").write_text(f"{wall:.1f}\n")


def table():
    rows = {}
    for label, _ in variants():
        p = OUT / slug(label) / "ensemble.csv"
        if p.exists():
            rows[label] = {r["h_mm"]: r for r in csv.DictReader(p.open())}
    base = rows.get("frictionless", {})
    print("| variant | h = 10 mm | vs μ = 0 | h = 20 mm | vs μ = 0 | wall s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for label, _ in variants():
        if label not in rows:
            continue
        cells = []
        for h in ("10", "20"):
            r = next((v for k, v in rows[label].items() if float(k) == float(h)), None)
            b = next((v for k, v in base.items() if float(k) == float(h)), None)
            if r is None:
                cells += ["–", "–"]
                continue
            m, sd = float(r["spread_mean_mm"]), float(r["spread_sd_mm"])
            cells.append(f"{m:.3f} ± {sd:.3f}")
            cells.append(
                f"{100 * (m / float(b['spread_mean_mm']) - 1):+.1f} %" if b else "–"
            )
        wall = (OUT / slug(label) / "wall_s.txt").read_text().strip()
        print(f"| {label} | " + " | ".join(cells) + f" | {wall} |")


if __name__ == "__main__":
    {"run": run, "table": table}[sys.argv[1]]()
