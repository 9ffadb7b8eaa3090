#!/usr/bin/env python3
"""How close can any fixed-bandwidth KDE of a uniform C-subset of the weeds run's hits come to
the true weed density? The bound behind issue 8's unmet goal "(c) at comparable error".

For each quota C and each isotropic bandwidth h of a grid, SUBSETS uniform C-subsets of the
weeds run's hits (what an equal-probability store of quota C holds) are turned into a Gaussian
KDE evaluated at the centres of the truth grid's cells, and compared with the truth by the
Hellinger distance of the two normalised grids (`compare_grids` of `run.py`). The best h is
chosen *knowing the truth*: no bandwidth selector can do better on average than this oracle,
so if its distance is above the goal's, the goal is out of reach for the map at that quota.
The same is tried at C = 1000 with Abramson's adaptive bandwidths (`h_i = h0 (f(x_i) /
g)^-alpha`, a pilot KDE of bandwidth h0, g its geometric mean over the points).

Reads the files `run.py` leaves in its work directory (`weeds/report.json`,
`weeds/observations.npy`, `weeds/truth.npy`); prints JSON.

    tools/bench/.venv/bin/python tools/bench/weeds_oracle.py [WORK] > docs/bench/weeds-oracle.json
"""

import json
import sys
from pathlib import Path

import numpy as np

SUBSETS = 8
QUOTAS = (1000, 3000)
BANDWIDTHS_M = (0.04, 0.06, 0.08, 0.1, 0.125, 0.15, 0.2)
SEED = 5


def hellinger(f, g):
    f, g = np.clip(f, 0, None).ravel(), np.clip(g, 0, None).ravel()
    bc = np.sum(np.sqrt(f / f.sum() * g / g.sum()))
    return float(np.sqrt(max(0.0, 1.0 - bc)))


def kde_at_centres(points, h, xs, ys):
    """The Gaussian KDE of `points` (bandwidth h) at the grid centres, rows along y."""
    out = np.zeros((len(ys), len(xs)))
    for chunk in np.array_split(points, max(1, len(points) // 50)):
        gx = np.exp(-0.5 * ((xs[None, :] - chunk[:, 0:1]) / h) ** 2)  # (k, nx)
        gy = np.exp(-0.5 * ((ys[None, :] - chunk[:, 1:2]) / h) ** 2)  # (k, ny)
        out += gy.T @ gx
    return out / (len(points) * 2 * np.pi * h * h)


def adaptive_at_centres(points, h0, alpha, xs, ys):
    """Abramson's adaptive KDE: each point's bandwidth from a pilot KDE at it."""
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    pilot = np.exp(-0.5 * d2 / (h0 * h0)).sum(1) / (len(points) * 2 * np.pi * h0 * h0)
    hi = h0 * (pilot / np.exp(np.mean(np.log(pilot)))) ** (-alpha)
    out = np.zeros((len(ys), len(xs)))
    for p, h in zip(points, hi):
        gx = np.exp(-0.5 * ((xs - p[0]) / h) ** 2)
        gy = np.exp(-0.5 * ((ys - p[1]) / h) ** 2)
        out += np.outer(gy, gx) / (2 * np.pi * h * h)
    return out / len(points)


def main(work: Path):
    weeds = work / "weeds"
    par = json.loads((weeds / "report.json").read_text())["parameters"]
    (ox, oy), r, n = par["grid_origin_m"], par["grid_resolution_m"], par["grid_cells_per_side"]
    truth = np.load(weeds / "truth.npy")
    hits = np.load(weeds / "observations.npy")[:, :2]
    xs, ys = ox + (np.arange(n) + 0.5) * r, oy + (np.arange(n) + 0.5) * r
    rng = np.random.default_rng(SEED)
    out = {"hits": len(hits), "grid": {"origin": [ox, oy], "resolution_m": r, "cells": n},
           "subsets": SUBSETS, "seed": SEED, "quotas": []}
    for c in QUOTAS:
        subsets = [hits[rng.choice(len(hits), c, replace=False)] for _ in range(SUBSETS)]
        rows = []
        for h in BANDWIDTHS_M:
            d = [hellinger(kde_at_centres(s, h, xs, ys), truth) for s in subsets]
            rows.append({"h_m": h, "hellinger_mean": float(np.mean(d)),
                         "hellinger_sd": float(np.std(d, ddof=1))})
            print(f"C = {c}, h = {h}: {np.mean(d):.4f} +- {np.std(d, ddof=1):.4f}",
                  file=sys.stderr, flush=True)
        best = min(rows, key=lambda x: x["hellinger_mean"])
        out["quotas"].append({"quota": c, "by_bandwidth": rows, "oracle_best": best})
    subsets = [hits[rng.choice(len(hits), 1000, replace=False)] for _ in range(SUBSETS)]
    out["adaptive_c1000"] = []
    for h0 in (0.08, 0.1, 0.125, 0.15):
        for alpha in (0.3, 0.5):
            d = [hellinger(adaptive_at_centres(s, h0, alpha, xs, ys), truth) for s in subsets]
            out["adaptive_c1000"].append({"h0_m": h0, "alpha": alpha,
                                          "hellinger_mean": float(np.mean(d)),
                                          "hellinger_sd": float(np.std(d, ddof=1))})
            print(f"adaptive, C = 1000, h0 = {h0}, alpha = {alpha}: {np.mean(d):.4f}",
                  file=sys.stderr, flush=True)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "work")
