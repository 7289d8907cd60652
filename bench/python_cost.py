#!/usr/bin/env python3
"""What a run costs from Python against the command line (docs/python.md).

Runs the built-in default case REPEATS times each way, alternating, on
one machine in one sitting:

- cli: `towspread run --quiet --out DIR` as a process (its wall time,
  process start included);
- python: `towspread.run(progress=False, out=DIR)` in this interpreter
  (the call's wall time; the package imported once before);

and for both the library's own clock, `summary.json`'s
`timing.total_seconds` (settling to the last file written). Prints each
repeat and the median, min and mean of each, and python / cli.

    cargo build --release
    pip install ./python            # or maturin develop --release
    python3 bench/python_cost.py [REPEATS]

Environment: TOWSPREAD (the binary, default target/release/towspread),
RAYON_NUM_THREADS as for any run.
"""

import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import towspread

ROOT = pathlib.Path(__file__).resolve().parent.parent
BIN = os.environ.get("TOWSPREAD", str(ROOT / "target/release/towspread"))


def total_seconds(out):
    with open(pathlib.Path(out) / "summary.json", encoding="utf-8") as f:
        return json.load(f)["timing"]["total_seconds"]


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    times = {"cli": [], "python": []}
    library = {"cli": [], "python": []}
    spreads = {}
    with tempfile.TemporaryDirectory(prefix="towspread-cost-") as tmp:
        # One warm-up of each (page cache, the thread pool, the team).
        subprocess.run([BIN, "run", "--quiet", "--out", f"{tmp}/warm-cli"], check=True, capture_output=True)
        towspread.run(progress=False, out=f"{tmp}/warm-py")
        for k in range(repeats):
            out = f"{tmp}/cli-{k}"
            t0 = time.perf_counter()
            subprocess.run([BIN, "run", "--quiet", "--out", out], check=True, capture_output=True)
            times["cli"].append(time.perf_counter() - t0)
            library["cli"].append(total_seconds(out))
            with open(pathlib.Path(out) / "summary.json", encoding="utf-8") as f:
                spreads["cli"] = [r["spread_mm"] for r in json.load(f)["results"]]
            out = f"{tmp}/py-{k}"
            t0 = time.perf_counter()
            r = towspread.run(progress=False, out=out)
            times["python"].append(time.perf_counter() - t0)
            library["python"].append(total_seconds(out))
            spreads["python"] = r.spread_mm.tolist()
            print(
                f"repeat {k + 1}: cli {times['cli'][-1]:.3f} s (library {library['cli'][-1]:.3f} s), "
                f"python {times['python'][-1]:.3f} s (library {library['python'][-1]:.3f} s)",
                flush=True,
            )
    assert spreads["cli"] == spreads["python"], spreads
    print(f"{'':>8} {'median s':>9} {'min s':>7} {'mean s':>7}   library: {'median s':>9} {'min s':>7}")
    for way in ("cli", "python"):
        t, lib = times[way], library[way]
        print(
            f"{way:>8} {statistics.median(t):>9.3f} {min(t):>7.3f} {statistics.mean(t):>7.3f}"
            f"            {statistics.median(lib):>9.3f} {min(lib):>7.3f}"
        )
    ratio = statistics.median(times["python"]) / statistics.median(times["cli"])
    lib_ratio = statistics.median(library["python"]) / statistics.median(library["cli"])
    print(f"python / cli: {ratio:.3f} (wall, median), {lib_ratio:.3f} (library clock, median); spreads identical")


if __name__ == "__main__":
    main()
