#!/usr/bin/python3
"""Drawbar pull against slip of the default track on dry sand: the soil model beside Wong's method.

Reads docs/drawbar.csv (written by build/tools/bench/drawbar) and draws docs/drawbar.png beside
it: the machine's drawbar pull (two tracks, kN) of the model and of Wong's method, and the
difference in per cent. Needs Debian's python3-matplotlib. Usage: tools/drawbar/plot.py [CSV [PNG]].
"""
import csv
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main():
    src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "docs", "drawbar.csv")
    dst = sys.argv[2] if len(sys.argv) > 2 else os.path.splitext(src)[0] + ".png"
    try:
        import matplotlib
    except ImportError:
        sys.exit("drawbar plot: needs matplotlib (apt-get install python3-matplotlib)")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with open(src) as f:
        rows = list(csv.DictReader(f))
    slip = [float(r["slip"]) for r in rows]
    model = [float(r["machine_model_drawbar_kN"]) for r in rows]
    wong = [float(r["machine_wong_drawbar_kN"]) for r in rows]
    fig, (ax, dx) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax.plot(slip, wong, "-", color="0.3", label="Wong's method")
    ax.plot(slip, model, "o", label="soil model (TrackSoilContact)")
    ax.set_xlabel("slip")
    ax.set_ylabel("drawbar pull, kN (20 t machine, two tracks)")
    ax.set_title("Drawbar pull on dry sand")
    ax.grid(True, alpha=0.3)
    ax.legend()
    dx.plot(slip, [100.0 * (m - w) / w for m, w in zip(model, wong)], "o-")
    dx.axhline(0.0, color="0.5", lw=0.8)
    dx.set_xlabel("slip")
    dx.set_ylabel("model - Wong, % of Wong")
    dx.set_title("Difference")
    dx.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(dst, dpi=100)
    print(dst)


if __name__ == "__main__":
    main()
