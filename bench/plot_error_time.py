#!/usr/bin/python3
"""Error against time: one panel per scene, PSNR over median ms, the Pareto front joined.

Usage: /usr/bin/python3 bench/plot_error_time.py out/bench/error_time.csv out/bench/error_time.png
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    rows = list(csv.DictReader(open(sys.argv[1])))
    scenes = []
    for r in rows:
        if r["scene"] not in scenes:
            scenes.append(r["scene"])
    cols = min(4, len(scenes))
    nrows = math.ceil(len(scenes) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
    markers = {"step": "o", "scale 0.5": "s", "bricks off": "^", "segments off": "v",
               "early term. off": "D", "all skips off": "X"}
    for ax, scene in zip(axes.flat, scenes):
        pts = [r for r in rows if r["scene"] == scene]
        for cfg, mk in markers.items():
            sel = [r for r in pts if r["config"] == cfg]
            if sel:
                ax.scatter([float(r["median_ms"]) for r in sel], [float(r["psnr"]) for r in sel],
                           marker=mk, label=cfg, s=28)
        for r in pts:
            if r["config"] in ("step", "scale 0.5"):
                ax.annotate(r["step"], (float(r["median_ms"]), float(r["psnr"])), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        front = sorted((float(r["median_ms"]), float(r["psnr"])) for r in pts if r["pareto"] == "1")
        if front:
            ax.plot([p[0] for p in front], [p[1] for p in front], "k--", lw=0.8, label="Pareto front")
        ax.set_xscale("log")
        ax.set_title(f"{pts[0]['mode']}", fontsize=9)
        ax.set_xlabel("ms per frame (median)", fontsize=8)
        ax.set_ylabel("PSNR dB vs reference", fontsize=8)
        ax.grid(True, which="both", lw=0.3)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(scenes):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6, loc="lower right")
    fig.suptitle("GL raycaster: error against time (labels: step in voxels)", fontsize=10)
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=110)
    print(f"wrote {sys.argv[2]}")


if __name__ == "__main__":
    main()
