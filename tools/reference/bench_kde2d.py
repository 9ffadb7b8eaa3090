#!/usr/bin/env python3
"""Time kde_diffusion.kde2d (PyPI kde-diffusion 1.0.5) on 10^5 points at 256^2, 512^2, 1024^2.

The same workload as `crates/grovemap/benches/kde2d.rs` (60 Gaussian blobs, sd 0.3-1.0 m,
over 60 m x 50 m; same distribution, not the same bits), default limits [min - R/4, max + R/4].
Prints the best and median of `repeats` runs per size.

Usage: .venv/bin/python tools/reference/bench_kde2d.py [repeats]
"""

import sys
import time

import numpy as np
import scipy
import kde_diffusion
from kde_diffusion import kde2d


def points(seed=2026, n=100_000):
    rng = np.random.default_rng(seed)
    centres = np.column_stack([rng.uniform(0, 60, 60), rng.uniform(0, 50, 60)])
    sds = rng.uniform(0.3, 1.0, 60)
    which = rng.integers(0, 60, n)
    return centres[which] + rng.normal(0.0, 1.0, (n, 2)) * sds[which, None]


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    xy = points()
    x, y = xy[:, 0].copy(), xy[:, 1].copy()
    print(f"kde_diffusion {kde_diffusion.__version__}, numpy {np.__version__}, "
          f"scipy {scipy.__version__}, N = {len(x)}")
    for n in (256, 512, 1024):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            _density, _grid, bw = kde2d(x, y, n=n)
            times.append(time.perf_counter() - t0)
        print(f"n = {n:4d}: best {min(times) * 1e3:8.1f} ms, median "
              f"{sorted(times)[len(times) // 2] * 1e3:8.1f} ms, h = ({bw[0]:.4f}, {bw[1]:.4f})")


if __name__ == "__main__":
    main()
