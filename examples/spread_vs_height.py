"""The spread-versus-h picture from Python: the model's spread w and 95 %
width against the height h, with Wilson's curve w = (12 A h)^(1/3), as
`towspread run` draws it in spread_vs_h.png (with --seeds N, the
ensemble's mean with ± 1 sd error bars).

    pip install ./python matplotlib
    python examples/spread_vs_height.py                 # the default case
    python examples/spread_vs_height.py cases/fig4_17_strain.toml --seeds 4
    python examples/spread_vs_height.py --heights 5 10 --out spread.png

It draws with matplotlib's Agg backend (no display needed). Without
matplotlib it prints the table and says so.
"""

import argparse
import sys

import numpy as np

import towspread


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", help="case file (default: the built-in default case)")
    ap.add_argument("--heights", type=float, nargs="+", help="heights h, mm (default: the case's)")
    ap.add_argument("--seeds", type=int, help="an ensemble of this many seeds")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a case key, as towspread run --set")
    ap.add_argument("--out", default="spread_vs_h.png", help="the picture (default: spread_vs_h.png)")
    ap.add_argument("--quiet", action="store_true", help="no progress")
    args = ap.parse_args(argv)

    case = (towspread.Case.from_file(args.case, args.sets) if args.case
            else towspread.Case.default(args.sets))
    if args.heights:
        case.set("setup.heights_mm", args.heights)
    result = towspread.run(case, seeds=args.seeds, progress=not args.quiet)

    t = result.table()
    h = t["h_mm"]
    if isinstance(result, towspread.EnsembleResult):
        w, w_sd = t["spread_mean_mm"], t["spread_sd_mm"]
        w95, w95_sd = t["spread95_mean_mm"], t["spread95_sd_mm"]
    else:
        w, w_sd = t["spread_mm"], None
        w95, w95_sd = t["spread95_mm"], None
    wilson = t["wilson_mm"]
    if w_sd is None:
        print("    h mm  spread mm  spread95 mm  Wilson mm")
        for row in zip(h, w, w95, wilson):
            print("{:>8.2f} {:>10.4f} {:>12.4f} {:>10.4f}".format(*row))
    else:
        print(f"means over {len(result.seeds)} seeds")
        print("    h mm  spread mm    sd mm  spread95 mm  Wilson mm")
        for row in zip(h, w, w_sd, w95, wilson):
            print("{:>8.2f} {:>10.4f} {:>8.4f} {:>12.4f} {:>10.4f}".format(*row))

    try:
        import matplotlib
    except ImportError:
        print("no picture: matplotlib is not installed (pip install matplotlib)", file=sys.stderr)
        return 0
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    # Wilson's curve through the heights: A from any height's w = (12 A h)^(1/3).
    area = wilson[0] ** 3 / (12.0 * h[0])
    hs = np.linspace(0.0, 1.05 * h.max(), 200)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(hs, np.cbrt(12.0 * area * hs), "k--", lw=1, label="Wilson (12 A h)$^{1/3}$")
    ax.errorbar(h, w, yerr=w_sd, fmt="o-", capsize=3, label="model w")
    ax.errorbar(h, w95, yerr=w95_sd, fmt="s:", capsize=3, label="model w$_{95}$")
    solver = result.members[0].solver if isinstance(result, towspread.EnsembleResult) else result.solver
    ax.set(xlabel="height h / mm", ylabel="spread / mm",
           title=f"{case.name} ({solver})", xlim=(0, None), ylim=(0, None))
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=150)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
