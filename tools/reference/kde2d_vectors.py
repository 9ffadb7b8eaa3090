#!/usr/bin/env python3
"""Generate the kde2d reference vectors in crates/grovemap/tests/data/kde2d/.

Runs `kde_diffusion.kde2d` (PyPI kde-diffusion 1.0.5, Botev's diffusion KDE) on seeded point
sets with EXPLICIT limits and writes one plain-text file per case. The Rust integration test
`crates/grovemap/tests/kde2d_reference.rs` reads them offline.

Points are rounded to 1e-4 m and written as decimal strings, and the reference is run on the
values parsed back from those strings, so Rust and Python see bit-identical inputs.

File format (whitespace separated, `#` starts a comment line):

    name <case>
    n <bins per axis>
    limits <xmin> <xmax> <ymin> <ymax>
    bandwidth <hx> <hy>            # kde2d's returned bandwidth, metres
    density_max <max> <ix> <iy>    # maximum of the full density grid and its cell
    density_min <min>
    points <N>
    <x> <y>                        # N lines
    cells <M>
    <ix> <iy> <density>            # M lines; density[ix, iy] at cell centre
                                   # (xmin + (ix + 1/2) dx / n, ymin + (iy + 1/2) dy / n)

Usage: .venv/bin/python tools/reference/kde2d_vectors.py [out_dir]
"""

import sys
from pathlib import Path

import numpy as np
import kde_diffusion
from kde_diffusion import kde2d

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else (
    Path(__file__).resolve().parents[2] / "crates" / "grovemap" / "tests" / "data" / "kde2d")


def r(v):
    """Shortest round-trip decimal of a float (numpy 2 scalars repr as np.float64(...))."""
    return repr(float(v))


def rounded(xy):
    """Round to 1e-4 m, return (strings, parsed floats)."""
    strs = [(f"{x:.4f}", f"{y:.4f}") for x, y in xy]
    vals = np.array([[float(a), float(b)] for a, b in strs])
    return strs, vals


def mixture(rng, n):
    comps = [((10.0, 5.0), (1.5, 0.8), 0.5), ((16.0, 9.0), (0.6, 1.2), 0.3),
             ((6.0, 11.0), (2.5, 2.5), 0.2)]
    which = rng.choice(len(comps), size=n, p=[c[2] for c in comps])
    pts = np.empty((n, 2))
    for i, (mu, sd, _) in enumerate(comps):
        m = which == i
        pts[m] = rng.normal(mu, sd, size=(m.sum(), 2))
    return pts


def multimodal(rng, n):
    centres = np.array([[2.0, 3.0], [55.0, 4.0], [30.0, 25.0], [5.0, 47.0], [58.0, 46.0]])
    which = rng.integers(0, len(centres), size=n)
    return centres[which] + rng.normal(0.0, 0.4, size=(n, 2))


def duplicates(rng):
    base = rng.normal((20.0, 10.0), (3.0, 2.0), size=(500, 2))
    spots = rng.normal((20.0, 10.0), (3.0, 2.0), size=(20, 2))
    dup = np.repeat(spots, 15, axis=0)  # 20 locations, 15 identical observations each
    pts = np.vstack([base, dup])
    return pts[rng.permutation(len(pts))]


def edges_case(rng):
    """Points on bin edges, on the closing edge and outside the limits [0, 64] x [0, 32]."""
    inner = rng.normal((32.0, 16.0), (9.0, 5.0), size=(400, 2))
    on_edges = rng.integers(0, 65, size=(60, 2)).astype(float)
    on_edges[:, 1] = np.minimum(on_edges[:, 1], 32.0)
    extra = np.array([[64.0, 32.0], [64.0, 0.0], [0.0, 32.0], [0.0, 0.0], [64.0, 10.5],
                      [10.5, 32.0], [-0.0001, 5.0], [64.0001, 5.0], [5.0, -0.0001],
                      [5.0, 32.0001], [70.0, 40.0], [-3.0, 12.0]])
    return np.vstack([inner, on_edges, extra])


def write_case(name, pts, n, limits, stride):
    strs, vals = rounded(pts)
    (xmin, xmax), (ymin, ymax) = limits
    density, _grid, bw = kde2d(vals[:, 0], vals[:, 1], n=n, limits=limits)
    assert density.shape == (n, n)
    imax = np.unravel_index(np.argmax(density), density.shape)
    lines = [f"# kde_diffusion {kde_diffusion.__version__}, numpy {np.__version__}",
             f"name {name}", f"n {n}",
             f"limits {r(xmin)} {r(xmax)} {r(ymin)} {r(ymax)}",
             f"bandwidth {r(bw[0])} {r(bw[1])}",
             f"density_max {r(density.max())} {imax[0]} {imax[1]}",
             f"density_min {r(density.min())}",
             f"points {len(strs)}"]
    lines += [f"{a} {b}" for a, b in strs]
    cells = [(i, j) for i in range(0, n, stride) for j in range(0, n, stride)]
    # Offset sub-grid too, so odd cells and the peak neighbourhood are covered.
    if stride > 1:
        cells += [(i, j) for i in range(stride // 2, n, stride) for j in range(stride // 2, n, stride)]
        ci, cj = imax
        cells += [(i, j) for i in range(max(ci - 3, 0), min(ci + 4, n))
                  for j in range(max(cj - 3, 0), min(cj + 4, n))]
    cells = sorted(set(cells))
    lines.append(f"cells {len(cells)}")
    lines += [f"{i} {j} {r(density[i, j])}" for i, j in cells]
    path = OUT / f"{name}.txt"
    path.write_text("\n".join(lines) + "\n")
    print(f"{name:24s} N={len(vals):5d} n={n:4d} h=({bw[0]:.6g}, {bw[1]:.6g}) "
          f"max={density.max():.6g} min={density.min():.3g} cells={len(cells)} "
          f"{path.stat().st_size / 1024:.0f} KiB")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    mix = mixture(np.random.default_rng(20261213), 2000)
    mix_limits = ((0.0, 24.0), (-2.0, 18.0))
    write_case("mixture_2000_n256", mix, 256, mix_limits, stride=8)
    write_case("mixture_2000_n64", mix, 64, mix_limits, stride=1)
    write_case("multimodal_1500_n256", multimodal(np.random.default_rng(7), 1500), 256,
               ((-5.0, 65.0), (-5.0, 55.0)), stride=8)
    few = np.random.default_rng(99).normal((3.0, -2.0), (1.0, 0.5), size=(300, 2))
    write_case("few_300_n256", few, 256, ((-1.0, 7.0), (-4.5, 0.5)), stride=8)
    write_case("duplicates_800_n256", duplicates(np.random.default_rng(5)), 256,
               ((8.0, 32.0), (2.0, 18.0)), stride=8)
    write_case("edges_472_n64", edges_case(np.random.default_rng(11)), 64,
               ((0.0, 64.0), (0.0, 32.0)), stride=1)
    # The sizes of the speed goal (512^2, 1024^2). On the multimodal set grovemap answers most
    # of the root's evaluations with its series in time instead of sweeps (its unit test
    # `the_reference_cases_at_512_and_1024_take_the_series` checks that it does); on the
    # mixture at 1024^2 it sweeps throughout.
    multi = multimodal(np.random.default_rng(512), 8000)
    write_case("multimodal_8000_n512", multi, 512, ((-5.0, 65.0), (-5.0, 55.0)), stride=32)
    write_case("multimodal_8000_n1024", multi, 1024, ((-5.0, 65.0), (-5.0, 55.0)), stride=64)
    write_case("mixture_4000_n1024", mixture(np.random.default_rng(1024), 4000), 1024,
               mix_limits, stride=64)


if __name__ == "__main__":
    main()
