#!/usr/bin/env python3
"""Generate the point-density reference vectors in crates/grovemap/tests/data/kde_points/.

SciPy's `gaussian_kde` (a direct sum over every point, in C) gives both references, on
seeded point sets:

- densities at query points with the diagonal bandwidth matrix `H = diag(hx^2, hy^2)` that
  grovemap's `Kde` evaluates: the kernel covariance is set to `H` by giving the estimator
  `H` as its data covariance (and `diag(hx, hy)` as its Cholesky factor) and a bandwidth
  factor of 1, then checked (`kde.covariance == H`). (scikit-learn's tree-based
  `KernelDensity` is not a reference at this precision: with `atol = rtol = 0` its results
  move by up to 1e-10 relative with the tree and leaf size.)
- Scott's rule: `gaussian_kde`'s default, whose kernel covariance is the data covariance
  times `n^(-1/3)` in 2-D; grovemap's `BandwidthRule::Scott` takes its diagonal,
  `h_j = sd_j n^(-1/6)` (sd with the `n - 1` divisor, as `np.cov`).
- Silverman's robust rule, `h_j = min(sd_j, IQR_j / 1.349) n^(-1/6)` (sd when the IQR is 0):
  no library has this 2-D form (R's `bw.nrd0` and statsmodels' `bw_silverman` are 1-D, with
  0.9 and `n^(-1/5)`), so the formula is grovemap's and the reference is NumPy's: `np.std`
  with `ddof=1` and the quartiles of `np.percentile` (linear interpolation, its default),
  which grovemap's selection-based quantile must reproduce. Two cases exist for it: outliers,
  where the IQR branch wins, and a majority of repeats, where the IQR is 0.
- Rectangle probabilities (`Kde::probability_in`, and `probability_in_rotated` for the
  isotropic cases): the KDE's mass in a box is, per point, a product of two normal interval
  masses (the rotated box's along its own axes, the points rotated into its frame), each from
  SciPy's `special.ndtr` on the side of the mean that avoids cancellation.

Points lie on the centres of the store's position quanta (cell 2 m, origin 0: quantum
2 / 65536 m, exact in binary), so the store reads back exactly the positions the references
saw. Each file (whitespace separated, `#` comment lines):

    name <case>
    bandwidth <hx> <hy>
    scott <hx> <hy>                 # gaussian_kde's sqrt(diag(covariance))
    silverman <hx> <hy>             # NumPy's std and percentiles in the robust rule
    points <N>
    <x> <y>                         # N lines
    queries <M>
    <x> <y> <density>               # M lines
    rects <K>
    <x0> <y0> <x1> <y1> <p>         # K lines
    rotated <K>                     # isotropic cases only
    <cx> <cy> <half_length> <half_width> <theta> <p>

Usage: .venv/bin/python tools/reference/kde_point_vectors.py [out_dir]
"""

import sys
from pathlib import Path

import numpy as np
import scipy
from scipy.special import ndtr
from scipy.stats import gaussian_kde

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else (
    Path(__file__).resolve().parents[2] / "crates" / "grovemap" / "tests" / "data" / "kde_points")
QUANTUM = 2.0 / 65536.0


def on_quanta(xy):
    """Each coordinate moved to the centre of its quantum (k + 1/2) q, k >= 0."""
    return (np.floor(xy / QUANTUM) + 0.5) * QUANTUM


def r(v):
    return repr(float(v))


def reference(points, queries, hx, hy):
    kde = gaussian_kde(points.T)
    h = np.diag([hx * hx, hy * hy])
    kde._data_covariance = h
    kde._data_cho_cov = np.diag([hx, hy])
    kde.set_bandwidth(1.0)
    assert np.array_equal(kde.covariance, h), kde.covariance
    return kde.evaluate(queries.T)


def silverman(points):
    n = len(points)
    h = []
    for v in points.T:
        sd = np.std(v, ddof=1)
        iqr = np.percentile(v, 75) - np.percentile(v, 25)
        h.append((min(sd, iqr / 1.349) if iqr > 0 else sd) * n ** (-1.0 / 6.0))
    return h


def interval(a, b):
    """Phi(b) - Phi(a), a <= b, elementwise, from the tail that keeps the digits."""
    return np.where(a > 0, ndtr(-a) - ndtr(-b), ndtr(b) - ndtr(a))


def box_mass(points, x0, y0, x1, y1, hx, hy):
    px = interval((x0 - points[:, 0]) / hx, (x1 - points[:, 0]) / hx)
    py = interval((y0 - points[:, 1]) / hy, (y1 - points[:, 1]) / hy)
    return float(np.mean(px * py))


def rotated_mass(points, cx, cy, l, w, theta, h):
    u = np.array([np.cos(theta), np.sin(theta)])
    v = np.array([-np.sin(theta), np.cos(theta)])
    d = points - np.array([cx, cy])
    local = np.column_stack([d @ u, d @ v])
    return box_mass(local, -l, -w, l, w, h, h)


def boxes(rng, points, k):
    """`k` boxes: around stored points, of sizes from 0.1 m to 6 m, and one far away."""
    out = []
    for i in range(k - 1):
        c = points[rng.integers(len(points))] + rng.normal(0, 0.5, 2)
        half = rng.uniform(0.05, 3.0, 2)
        out.append((c[0] - half[0], c[1] - half[1], c[0] + half[0], c[1] + half[1]))
    out.append((100.0, 100.0, 101.0, 102.0))
    return out


def write(name, points, queries, hx, hy):
    dens = reference(points, queries, hx, hy)
    scott = np.sqrt(np.diag(gaussian_kde(points.T).covariance))
    silv = silverman(points)
    lines = [f"# scipy {scipy.__version__} gaussian_kde, numpy {np.__version__}",
             f"name {name}", f"bandwidth {r(hx)} {r(hy)}", f"scott {r(scott[0])} {r(scott[1])}",
             f"silverman {r(silv[0])} {r(silv[1])}",
             f"points {len(points)}"]
    lines += [f"{r(x)} {r(y)}" for x, y in points]
    lines.append(f"queries {len(queries)}")
    lines += [f"{r(x)} {r(y)} {r(d)}" for (x, y), d in zip(queries, dens)]
    # The boxes' own generator, seeded from the case's sizes, so earlier cases stay as they were.
    rng = np.random.default_rng(len(points) * 7919 + len(queries))
    rects = boxes(rng, points, 30)
    lines.append(f"rects {len(rects)}")
    lines += [" ".join(r(v) for v in b) + " " + r(box_mass(points, *b, hx, hy)) for b in rects]
    if hx == hy:
        rot = []
        for (x0, y0, x1, y1) in boxes(rng, points, 30):
            c = ((x0 + x1) / 2, (y0 + y1) / 2)
            l, w, th = (x1 - x0) / 2, (y1 - y0) / 2, float(rng.uniform(-np.pi, np.pi))
            rot.append((c[0], c[1], l, w, th, rotated_mass(points, c[0], c[1], l, w, th, hx)))
        lines.append(f"rotated {len(rot)}")
        lines += [" ".join(r(v) for v in t) for t in rot]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"{name}.txt").write_text("\n".join(lines) + "\n")
    print(f"{name}: {len(points)} points, {len(queries)} queries, peak {dens.max():.4g}")


def main():
    rng = np.random.default_rng(20261225)
    # Weed-like patches and a worker's path, h = 0.3 m (the map's default).
    patches = np.vstack([rng.normal(c, 0.4, size=(300, 2)) for c in ((5, 5), (12, 8), (8, 15))])
    path = np.column_stack([rng.uniform(2, 18, 400), 11 + rng.normal(0, 0.15, 400)])
    pts = on_quanta(np.vstack([patches, path]))
    q = np.vstack([pts[rng.choice(len(pts), 150)] + rng.normal(0, 0.2, (150, 2)),
                   rng.uniform(0, 20, (100, 2)),
                   [[5.0, 5.0], [40.0, 40.0], [12.0, 8.0 + 2.5]]])
    write("patches_isotropic", pts, q, 0.3, 0.3)
    # Anisotropic bandwidth, a row-aligned spread.
    pts = on_quanta(np.column_stack([rng.uniform(1, 30, 2000), 6 + rng.normal(0, 0.5, 2000)]))
    q = np.column_stack([rng.uniform(0, 31, 250), rng.uniform(3, 9, 250)])
    write("row_anisotropic", pts, q, 0.8, 0.15)
    # Small bandwidth, repeated positions (a stationary object seen scan after scan).
    spots = on_quanta(rng.uniform(1, 9, (25, 2)))
    pts = np.vstack([np.repeat(spots, 20, axis=0), on_quanta(rng.uniform(1, 9, (300, 2)))])
    q = np.vstack([spots + rng.normal(0, 0.03, spots.shape), rng.uniform(0, 10, (200, 2))])
    write("repeats_narrow", pts, q, 0.05, 0.05)
    # Outliers: a tight cluster and a few far points (Silverman's IQR branch wins).
    pts = on_quanta(np.vstack([rng.normal((10, 10), (0.5, 0.3), (500, 2)),
                               rng.uniform(0, 60, (15, 2))]))
    q = np.vstack([pts[rng.choice(500, 100)] + rng.normal(0, 0.2, (100, 2)),
                   rng.uniform(0, 60, (60, 2))])
    write("outliers_robust", pts, q, 0.25, 0.25)
    # A majority at one spot (a parked machine): both IQRs 0, so the sd is used.
    spot = on_quanta(np.array([[4.0, 7.0]]))
    pts = np.vstack([np.repeat(spot, 300, axis=0), on_quanta(rng.uniform(0, 10, (200, 2)))])
    q = np.vstack([spot + rng.normal(0, 0.1, (80, 2)), rng.uniform(0, 10, (80, 2))])
    write("majority_repeats", pts, q, 0.2, 0.2)


if __name__ == "__main__":
    main()
