#!/usr/bin/env python3
"""Side-by-side benchmarks of grovemap against the tools users would otherwise pick (issue 8).

One command (after `tools/bench/setup.sh`):

    tools/bench/.venv/bin/python tools/bench/run.py            # about 4 min on 2 cores
    tools/bench/.venv/bin/python tools/bench/run.py --scale 0.1 --runs 2   # a quick look

It writes seeded workloads (.npy) into a git-ignored work directory (tools/bench/work), runs
grovemap's side through its own binary (`grovemap bench-peer ...`, which times itself and prints
JSON), runs every peer on the same files, each in a fresh Python process (so that its peak
resident memory is its own), checks every answer against an exact brute-force evaluation in
numpy, and writes `docs/bench/peers.md` (tables and the issue's goals, met or not) and
`docs/bench/peers.json` (every figure).

Workloads (issue 8, section 2; issue 3, section 5):
  (a) point densities, h = 0.3 m, truncation at r = sqrt(2 ln 1e9) = 6.44 h: 10^4 and 10^6
      stored points (40 Gaussian blobs over 60 m x 50 m), 10^6 uniform query points;
  (b) whole maps on 10^5 points (60 blobs): kde2d with bandwidth selection at 256^2, 512^2,
      1024^2 (grovemap against kde-diffusion), and a fixed-bandwidth grid at the same sizes
      (grovemap's GridKde against KDEpy's FFTKDE);
  (c) the weeds scenario (`grovemap simulate weeds`): grovemap's bounded store at C = 1000
      against OctoMap (pyoctomap) at 0.1 m and 0.05 m: memory, insertion, point queries and
      each map's error against the true weed density, on the truth grid and summed over
      blocks up to 2 m; then the same run thinned to the paper's (and the issue's) hit count,
      about 20,000 (every k-th scan), for memory and error;
  (d) kde2d at 1024^2 (grovemap against kde-diffusion) on other point sets, to show how the
      ratio of (b) depends on the data: the weeds run's hits, a uniform 1000 of them (what the
      bounded store holds), and seeded blob mixtures from 2000 to 10^5 points.

Times are medians of `--runs` runs. Slow peers are timed on a prefix of the query points (a
random subsample, the queries being i.i.d.) sized to about `--budget` seconds per run, and the
time is scaled to all the queries; the table says so. Times on a loaded machine are noisy:
compare the ratios, which are measured in the same run.
"""

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
H = 0.3  # bandwidth of workload (a), metres
EPS = 1e-9  # grovemap's default truncation accuracy, relative to the kernel peak
RADIUS = float(np.sqrt(2.0 * np.log(1.0 / EPS)))  # window radius in bandwidths (6.4379)
THRESH = 1e-6  # accuracy is measured where the exact density is above THRESH * peak


# ----------------------------------------------------------------------------------------------
# Shared helpers


def rss_now():
    """(VmRSS, VmHWM) of this process in bytes."""
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS:", "VmHWM:")):
                k, v = line.split(":")
                out[k] = int(v.split()[0]) * 1024
    return out.get("VmRSS", 0), out.get("VmHWM", 0)


def median(v):
    return float(np.median(v)) if len(v) else float("nan")


def timed(f):
    """f() with its wall-clock time and this process's CPU time (all threads), seconds."""
    c0, t0 = time.process_time(), time.perf_counter()
    v = f()
    return v, (time.perf_counter() - t0, time.process_time() - c0)


def timing(key, times):
    """The runs' wall and CPU times and their medians, under grovemap bench-peer's keys."""
    wall, cpu = [t[0] for t in times], [t[1] for t in times]
    return {f"{key}_s": wall, f"{key}_median_s": median(wall),
            f"{key}_cpu_s": cpu, f"{key}_cpu_median_s": median(cpu)}


def exact_density(stored, queries, hx, hy, chunk_elems=20_000_000):
    """The Gaussian KDE of eq. (2) with H = diag(hx, hy) at `queries`, summed over every stored
    point (no window), in float64."""
    n = len(stored)
    out = np.empty(len(queries))
    step = max(1, chunk_elems // n)
    sx, sy = stored[:, 0], stored[:, 1]
    norm = 1.0 / (2.0 * np.pi * hx * hy * n)
    for i in range(0, len(queries), step):
        q = queries[i : i + step]
        z = ((q[:, 0:1] - sx[None, :]) / hx) ** 2
        z += ((q[:, 1:2] - sy[None, :]) / hy) ** 2
        out[i : i + step] = np.exp(-0.5 * z).sum(axis=1) * norm
    return out


def max_rel_error(approx, exact, peak=None):
    """Max relative error where the exact value is above THRESH times its peak."""
    approx = np.asarray(approx, dtype=float)
    exact = np.asarray(exact, dtype=float)
    peak = float(exact.max()) if peak is None else peak
    m = exact > THRESH * peak
    if not m.any():
        return float("nan")
    return float(np.max(np.abs(approx[m] - exact[m]) / exact[m]))


def compare_grids(f, g, cell_area):
    """Hellinger distance (both normalised to unit mass), Pearson correlation, ISE: the same
    formulas as grovemap_sim::experiment::compare_grids."""
    f = np.asarray(f, dtype=float).ravel()
    g = np.asarray(g, dtype=float).ravel()
    sf, sg = f.sum(), g.sum()
    bc = np.sum(np.sqrt(np.clip(f, 0, None) / sf * np.clip(g, 0, None) / sg))
    return {
        "hellinger": float(np.sqrt(max(0.0, 1.0 - bc))),
        "correlation": float(np.corrcoef(f, g)[0, 1]),
        "ise": float(np.sum((f - g) ** 2) * cell_area),
    }


# ----------------------------------------------------------------------------------------------
# Workloads


def blobs(rng, n, k, sd_range, w, h, clamp):
    c = np.column_stack([rng.uniform(0, w, k), rng.uniform(0, h, k)])
    sd = rng.uniform(sd_range[0], sd_range[1], k)
    which = rng.integers(0, k, n)
    p = c[which] + rng.normal(0.0, 1.0, (n, 2)) * sd[which, None]
    if clamp:
        p[:, 0] = np.clip(p[:, 0], 0, w)
        p[:, 1] = np.clip(p[:, 1], 0, h)
    return p


def make_workloads(work, scale, grovemap):
    work.mkdir(parents=True, exist_ok=True)
    files = {}
    rng = np.random.default_rng(2026_08)
    for n in (10_000, 1_000_000):
        m = max(1000, int(n * min(1.0, scale))) if n > 10_000 else n
        path = work / f"a_stored_{n}.npy"
        np.save(path, blobs(np.random.default_rng(n), m, 40, (0.3, 3.0), 60, 50, True))
        files[f"a_stored_{n}"] = path
    nq = max(10_000, int(1_000_000 * scale))
    q = np.column_stack([rng.uniform(0, 60, nq), rng.uniform(0, 50, nq)])
    files["a_queries"] = work / "a_queries.npy"
    np.save(files["a_queries"], q)
    nb = max(10_000, int(100_000 * min(1.0, scale)))
    files["b_points"] = work / "b_points.npy"
    np.save(files["b_points"], blobs(np.random.default_rng(2026), nb, 60, (0.3, 1.0), 60, 50, False))
    weeds = work / "weeds"
    # The run is cached, but a rebuilt grovemap may classify or place the hits otherwise:
    # run it again when the binary is newer than the cached observations.
    cached = weeds / "observations.npy"
    if (not cached.exists() or not (weeds / "report.json").exists()
            or os.path.getmtime(grovemap) > os.path.getmtime(cached)):
        print("running grovemap simulate weeds (the paper's Section 6.1 run) ...", flush=True)
        subprocess.run([grovemap, "simulate", "weeds", "--out", str(weeds)], check=True,
                       stdout=subprocess.DEVNULL)
    files["weeds"] = weeds
    return files


# ----------------------------------------------------------------------------------------------
# Peers, each run in its own process (`run.py --worker SPEC`)


class FixedBandwidthKde:
    """scipy.stats.gaussian_kde with the bandwidth matrix fixed to H = diag(hx^2, hy^2).

    gaussian_kde's bandwidth is a scalar factor times the data covariance; a fixed diagonal H
    needs the covariance computation overridden (a subclass, checked against brute force in
    the accuracy column)."""

    @staticmethod
    def make(data, hx, hy):
        from scipy.stats import gaussian_kde

        class K(gaussian_kde):
            def _compute_covariance(self):
                self.factor = 1.0
                self.covariance = np.diag([hx * hx, hy * hy])
                self.cho_cov = np.linalg.cholesky(self.covariance).astype(np.float64)
                self.log_det = 2 * np.log(np.diag(self.cho_cov * np.sqrt(2 * np.pi))).sum()

        return K(data.T)


def point_peer(system, stored, hx, hy):
    """Builds `system` over `stored`; returns (evaluate(queries) -> densities, structure bytes)."""
    if system == "scipy_gaussian_kde":
        k = FixedBandwidthKde.make(stored, hx, hy)
        return (lambda q: k.evaluate(q.T)), int(k.dataset.nbytes)
    if system.startswith("sklearn_kd_rtol"):
        from sklearn.neighbors import KernelDensity

        rtol = float(system[len("sklearn_kd_rtol"):])
        scale = np.array([1.0 / hx, 1.0 / hy])
        k = KernelDensity(kernel="gaussian", bandwidth=1.0, algorithm="kd_tree", rtol=rtol,
                          atol=0.0).fit(stored * scale)
        nbytes = sum(int(a.nbytes) for a in k.tree_.get_arrays())
        return (lambda q: np.exp(k.score_samples(q * scale)) / (hx * hy)), nbytes
    if system == "scipy_ckdtree_window":
        from scipy.spatial import cKDTree

        scale = np.array([1.0 / hx, 1.0 / hy])
        tree = cKDTree(stored * scale)
        norm = 1.0 / (2.0 * np.pi * hx * hy * len(stored))

        def evaluate(q, chunk=2000):
            out = np.zeros(len(q))
            for i in range(0, len(q), chunk):
                qt = cKDTree(q[i : i + chunk] * scale)
                d = qt.sparse_distance_matrix(tree, RADIUS, output_type="ndarray")
                np.add.at(out, i + d["i"], np.exp(-0.5 * d["v"] ** 2))
            return out * norm

        return evaluate, None
    raise ValueError(system)


def worker_points(spec):
    import scipy.spatial  # noqa: F401  (imported before the memory baseline)
    import scipy.stats  # noqa: F401
    import sklearn.neighbors  # noqa: F401

    stored = np.load(spec["stored"])
    queries = np.load(spec["queries"])
    hx, hy = spec["bandwidth"]
    base, _ = rss_now()
    t0 = time.perf_counter()
    evaluate, nbytes = point_peer(spec["system"], stored, hx, hy)
    build = time.perf_counter() - t0
    k_acc = spec["accuracy_queries"]
    # Pilot on the accuracy prefix, then size the timed subsample to about `budget` seconds.
    t0 = time.perf_counter()
    acc_values = evaluate(queries[:k_acc])
    pilot = time.perf_counter() - t0
    per_query = pilot / k_acc
    m = int(min(len(queries), max(k_acc, spec["budget_s"] / max(per_query, 1e-12))))
    times = [timed(lambda: evaluate(queries[:m]))[1] for _ in range(spec["runs"])]
    _, peak = rss_now()
    t = timing("query", times)
    return {
        "system": spec["system"],
        "build_s": build,
        "timed_queries": m,
        "total_queries": len(queries),
        **t,
        "query_scaled_s": t["query_median_s"] * len(queries) / m,
        "query_cpu_scaled_s": t["query_cpu_median_s"] * len(queries) / m,
        "subsampled": m < len(queries),
        "structure_bytes": nbytes,
        "rss_peak_above_baseline_bytes": max(0, peak - base),
        "values": acc_values.tolist(),
    }


def worker_kde_diffusion(spec):
    from kde_diffusion import kde2d

    pts = np.load(spec["points"])
    x, y = pts[:, 0].copy(), pts[:, 1].copy()
    base, _ = rss_now()
    times = []
    for _ in range(spec["runs"]):
        (density, grid, bw), t = timed(lambda: kde2d(x, y, n=spec["n"]))
        times.append(t)
    _, peak = rss_now()
    np.save(spec["out"], np.ascontiguousarray(density.T))  # to [iy, ix]
    gx, gy = grid
    return {
        "system": "kde_diffusion",
        **timing("time", times),
        "bandwidth_m": [float(bw[0]), float(bw[1])],
        "limits": [float(gx[0]), float(gx[0] + (gx[1] - gx[0]) * spec["n"]),
                   float(gy[0]), float(gy[0] + (gy[1] - gy[0]) * spec["n"])],
        "rss_peak_above_baseline_bytes": max(0, peak - base),
    }


def worker_fftkde(spec):
    from KDEpy import FFTKDE

    pts = np.load(spec["points"])
    hx, hy = spec["bandwidth"]
    ox, oy = spec["origin"]
    r, n = spec["resolution"], spec["cells"]
    scale = np.array([1.0 / hx, 1.0 / hy])
    gx = (ox + (np.arange(n) + 0.5) * r) / hx
    gy = (oy + (np.arange(n) + 0.5) * r) / hy
    # KDEpy wants the grid points sorted with the first coordinate slowest.
    grid = np.column_stack([np.repeat(gx, n), np.tile(gy, n)])
    data = pts * scale
    base, _ = rss_now()
    times = []
    for _ in range(spec["runs"]):
        values, t = timed(lambda: FFTKDE(kernel="gaussian", bw=1.0).fit(data).evaluate(grid))
        times.append(t)
    _, peak = rss_now()
    dens = values.reshape(n, n).T / (hx * hy)  # [ix, iy] -> [j, i]
    np.save(spec["out"], np.ascontiguousarray(dens))
    return {
        "system": "kdepy_fftkde",
        **timing("time", times),
        "rss_peak_above_baseline_bytes": max(0, peak - base),
    }


def worker_octomap(spec):
    import pyoctomap

    obs = np.load(spec["points"])
    queries = np.load(spec["queries"])
    res = spec["resolution"]
    z = spec["z"]
    hits = np.column_stack([obs[:, 0], obs[:, 1], np.full(len(obs), z)])
    base, _ = rss_now()
    times = []
    tree = None
    for _ in range(spec["runs"]):
        del tree
        tree = pyoctomap.OcTree(res)

        def insert():
            tree.updateNodes(hits, True)
            tree.updateInnerOccupancy()

        times.append(timed(insert)[1])
    _, peak = rss_now()
    # Point queries: occupancy probability of the voxel at each query (0.5 when unknown).
    m = min(len(queries), spec["max_queries"])
    q3 = np.column_stack([queries[:m, 0], queries[:m, 1], np.full(m, z)])
    def query():
        for p in q3:
            node = tree.search(p)
            if node is not None:
                node.getOccupancy()

    qtimes = [timed(query)[1] for _ in range(spec["runs"])]
    # The occupied leaves as an area density on the truth grid.
    ox, oy = spec["grid_origin"]
    r, n = spec["grid_resolution"], spec["grid_cells"]
    occ = np.zeros((n, n))
    leaves = occupied = 0
    for it in tree.begin_leafs():
        leaves += 1
        if tree.isNodeOccupied(it):
            occupied += 1
            x, y, _ = it.getCoordinate()
            i, j = int((x - ox) // r), int((y - oy) // r)
            if 0 <= i < n and 0 <= j < n:
                occ[j, i] += it.getSize() ** 2
    np.save(spec["out"], occ)
    mem = int(tree.memoryUsage())
    qt = timing("query", qtimes)
    return {
        "system": f"octomap_{res}",
        "resolution_m": res,
        "hits": len(hits),
        **timing("insert", times),
        **qt,
        "memory_usage_bytes": mem,
        "nodes": int(tree.size()),
        "leaves": leaves,
        "occupied_leaves": occupied,
        "bytes_per_occupied_leaf": mem / max(occupied, 1),
        "bytes_per_hit": mem / len(hits),
        "timed_queries": m,
        "total_queries": len(queries),
        "query_scaled_s": qt["query_median_s"] * len(queries) / m,
        "query_cpu_scaled_s": qt["query_cpu_median_s"] * len(queries) / m,
        "rss_peak_above_baseline_bytes": max(0, peak - base),
    }


WORKERS = {
    "points": worker_points,
    "kde_diffusion": worker_kde_diffusion,
    "fftkde": worker_fftkde,
    "octomap": worker_octomap,
}


def in_worker(kind, **spec):
    """Runs one peer measurement in a fresh interpreter; returns its JSON."""
    spec["kind"] = kind
    # One core against one core: numpy's BLAS (kde-diffusion's `wy @ a2 @ wx`) would otherwise
    # start a thread per CPU, which on a shared machine spin-waits for descheduled threads.
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    p = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", json.dumps(spec)],
                       check=True, capture_output=True, text=True, env=env)
    return json.loads(p.stdout.strip().splitlines()[-1])


def grovemap_json(grovemap, *args):
    p = subprocess.run([grovemap, "bench-peer", *map(str, args)], check=True,
                       capture_output=True, text=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


# ----------------------------------------------------------------------------------------------
# The three workloads


def bench_points(files, work, runs, budget, scale):
    queries_path = files["a_queries"]
    queries = np.load(queries_path)
    out = []
    for n in (10_000, 1_000_000):
        stored_path = files[f"a_stored_{n}"]
        stored = np.load(stored_path)
        big = len(stored) > 100_000
        k_acc = 200 if big else 1000
        print(f"(a) {len(stored)} stored, {len(queries)} queries: exact densities on "
              f"{k_acc} queries ...", flush=True)
        exact = exact_density(stored, queries[:k_acc], H, H)
        peak = float(exact.max())
        # With 10^6 stored points a query sums about 4000 kernels: grovemap too is timed on a
        # prefix (10^5 queries at --scale 1) and scaled.
        m = max(k_acc, int(100_000 * scale)) if big else len(queries)
        q_path = queries_path
        if m < len(queries):
            q_path = work / f"a_queries_first_{m}.npy"
            np.save(q_path, queries[:m])
        g_out = work / f"a_{n}_grovemap.npy"
        g = grovemap_json(GROVEMAP, "points", "--stored", stored_path, "--queries", q_path,
                          "--bandwidth", f"{H},{H}", "--accuracy", EPS, "--runs", runs,
                          "--out", g_out)
        f = len(queries) / m
        g.update(timed_queries=m, subsampled=m < len(queries),
                 query_scaled_s=g["query_one_core_median_s"] * f,
                 query_cpu_scaled_s=g["query_one_core_cpu_median_s"] * f,
                 query_all_cores_scaled_s=g["query_all_cores_median_s"] * f)
        g["max_rel_error"] = max_rel_error(np.load(g_out)[:k_acc], exact, peak)
        g["max_abs_error_rel_to_peak"] = float(np.max(np.abs(np.load(g_out)[:k_acc] - exact)) / peak)
        row = {"stored": len(stored), "queries": len(queries), "accuracy_queries": k_acc,
               "grovemap": g, "peers": []}
        t_g = g["query_cpu_scaled_s"]
        print(f"    grovemap: {t_g:.3f} s CPU one core for all queries (timed {m}), max rel err "
              f"{g['max_rel_error']:.2e}", flush=True)
        for system in ("scipy_gaussian_kde", "sklearn_kd_rtol0", "sklearn_kd_rtol1e-4",
                       "scipy_ckdtree_window"):
            r = in_worker("points", system=system, stored=str(stored_path),
                          queries=str(queries_path), bandwidth=[H, H],
                          accuracy_queries=k_acc, runs=runs, budget_s=budget)
            v = np.array(r.pop("values"))
            r["max_rel_error"] = max_rel_error(v, exact, peak)
            r["max_abs_error_rel_to_peak"] = float(np.max(np.abs(v - exact)) / peak)
            r["ratio_grovemap_over_peer"] = t_g / r["query_cpu_scaled_s"]
            r["ratio_grovemap_over_peer_wall"] = g["query_scaled_s"] / r["query_scaled_s"]
            print(f"    {system}: {r['query_cpu_scaled_s']:.3f} s CPU for all queries (timed "
                  f"{r['timed_queries']}), grovemap/peer {r['ratio_grovemap_over_peer']:.2e}, "
                  f"max rel err {r['max_rel_error']:.2e}", flush=True)
            row["peers"].append(r)
        out.append(row)
    return out


def grid_centres(origin, r, n):
    return origin + (np.arange(n) + 0.5) * r


def sample_cells(rng, n, k):
    idx = rng.choice(n * n, size=min(k, n * n), replace=False)
    return idx // n, idx % n  # (iy, ix)


def grid_peak(pts, dens, cx, cy, hx, hy, exact):
    """The exact density's peak, estimated as the larger of its value at the grid's densest
    cell and its largest value on the sampled cells."""
    j, i = np.unravel_index(np.argmax(dens), dens.shape)
    at = float(exact_density(pts, np.array([[cx[i], cy[j]]]), hx, hy)[0])
    return max(at, float(exact.max()))


def grid_errors(r, dens, iy, ix, exact, peak):
    v = dens[iy, ix]
    r["max_rel_error"] = max_rel_error(v, exact, peak)
    r["max_abs_error_rel_to_peak"] = float(np.max(np.abs(v - exact)) / peak)


def merged_rounds(rounds, key):
    """One system's JSON from its rounds: the last round's, with every round's run times
    (`{key}_s`, `{key}_cpu_s`) joined and their medians recomputed."""
    out = dict(rounds[-1])
    for k in (key, f"{key}_cpu"):
        out[f"{k}_s"] = [t for r in rounds for t in r[f"{k}_s"]]
        out[f"{k}_median_s"] = median(out[f"{k}_s"])
    out["rounds"] = len(rounds)
    return out


def kde2d_against_reference(points, n, runs, g_out, ref_out, rounds):
    """grovemap's kde2d and kde-diffusion on the same `points` at `n`^2 (their JSON and
    densities), with grovemap's agreement with the reference set on its JSON.

    The two are timed in `rounds` alternating rounds of `runs` runs each (grovemap's process,
    then the reference's), so that a change of the shared host's speed during the measurement
    falls on both rather than on one: each system's medians are over all its rounds' runs, and
    the reference's JSON keeps each round's own ratio of CPU medians (`speedup_by_round`)."""
    gs, refs = [], []
    for _ in range(rounds):
        gs.append(grovemap_json(GROVEMAP, "kde2d", "--points", points, "--n", n, "--runs",
                                runs, "--out", g_out))
        refs.append(in_worker("kde_diffusion", points=str(points), n=n, runs=runs,
                              out=str(ref_out)))
    g, ref = merged_rounds(gs, "kde2d"), merged_rounds(refs, "time")
    ref["speedup_by_round"] = [r["time_cpu_median_s"] / x["kde2d_cpu_median_s"]
                               for x, r in zip(gs, refs)]
    gd, rd = np.load(g_out), np.load(ref_out)
    g["bandwidth_rel_diff_vs_reference"] = float(max(
        abs(a / b - 1) for a, b in zip(g["bandwidth_m"], ref["bandwidth_m"])))
    g["max_abs_diff_vs_reference_rel_to_max"] = float(np.max(np.abs(gd - rd)) / rd.max())
    return g, ref, gd, rd


def bench_kde2d(files, work, runs, rounds, sizes):
    pts = np.load(files["b_points"])
    rng = np.random.default_rng(7)
    out = []
    for n in sizes:
        print(f"(b) kde2d, {len(pts)} points, {n}^2 ...", flush=True)
        g, ref, gd, rd = kde2d_against_reference(
            files["b_points"], n, runs, work / f"b_{n}_grovemap_kde2d.npy",
            work / f"b_{n}_kde_diffusion.npy", rounds)
        x0, x1, y0, y1 = g["limits"]
        cx = grid_centres(x0, (x1 - x0) / n, n)
        cy = grid_centres(y0, (y1 - y0) / n, n)
        iy, ix = sample_cells(rng, n, 2000)
        cells = np.column_stack([cx[ix], cy[iy]])
        # Exact KDE with each system's own selected bandwidth, at the cell centres.
        for r, dens in ((g, gd), (ref, rd)):
            hx, hy = r["bandwidth_m"]
            exact = exact_density(pts, cells, hx, hy)
            grid_errors(r, dens, iy, ix, exact, grid_peak(pts, dens, cx, cy, hx, hy, exact))
        ref["ratio_grovemap_over_peer"] = g["kde2d_cpu_median_s"] / ref["time_cpu_median_s"]
        ref["ratio_grovemap_over_peer_wall"] = g["kde2d_median_s"] / ref["time_median_s"]
        print(f"    CPU: grovemap {g['kde2d_cpu_median_s']*1e3:.1f} ms, kde-diffusion "
              f"{ref['time_cpu_median_s']*1e3:.1f} ms, ratio {ref['ratio_grovemap_over_peer']:.3f} "
              f"(speed-up by round: {', '.join(f'{x:.1f}' for x in ref['speedup_by_round'])})",
              flush=True)
        # Fixed bandwidth (grovemap's selected one) on a square-cell n x n grid over the limits.
        hx, hy = g["bandwidth_m"]
        res = max(x1 - x0, y1 - y0) / n
        gg_out = work / f"b_{n}_grovemap_grid.npy"
        gg = grovemap_json(GROVEMAP, "grid", "--points", files["b_points"], "--bandwidth",
                           f"{hx},{hy}", "--origin", f"{x0},{y0}", "--resolution", res,
                           "--cells", n, "--runs", runs, "--out", gg_out)
        ff_out = work / f"b_{n}_fftkde.npy"
        ff = in_worker("fftkde", points=str(files["b_points"]), bandwidth=[hx, hy],
                       origin=[x0, y0], resolution=res, cells=n, runs=runs, out=str(ff_out))
        sx = grid_centres(x0, res, n)
        sy = grid_centres(y0, res, n)
        exact = exact_density(pts, np.column_stack([sx[ix], sy[iy]]), hx, hy)
        for r, path in ((gg, gg_out), (ff, ff_out)):
            dens = np.load(path)
            grid_errors(r, dens, iy, ix, exact, grid_peak(pts, dens, sx, sy, hx, hy, exact))
        ff["ratio_grovemap_over_peer"] = gg["grid_cpu_median_s"] / ff["time_cpu_median_s"]
        ff["ratio_grovemap_over_peer_wall"] = gg["grid_median_s"] / ff["time_median_s"]
        print(f"    fixed h, CPU: grovemap grid {gg['grid_cpu_median_s']*1e3:.1f} ms, FFTKDE "
              f"{ff['time_cpu_median_s']*1e3:.1f} ms, ratio {ff['ratio_grovemap_over_peer']:.3f}",
              flush=True)
        out.append({"n": n, "points": len(pts), "accuracy_cells": len(ix),
                    "grovemap_kde2d": g, "kde_diffusion": ref,
                    "grovemap_grid": gg, "kdepy_fftkde": ff})
    return out


def kde2d_sets(files, work):
    """The point sets of workload (d): (name, .npy path, count), written into `work`."""
    obs = np.load(files["weeds"] / "observations.npy")[:, :2]
    sets = [("weeds run, all hits", obs),
            ("weeds run, a uniform 1000 of the hits (a C = 1000 store)",
             obs[np.random.default_rng(1000).choice(len(obs), 1000, replace=False)]),
            ("2,000 points, 200 blobs, sd 0.05-0.2 m",
             blobs(np.random.default_rng(31), 2000, 200, (0.05, 0.2), 60, 50, False)),
            ("20,000 points, 60 blobs, sd 0.05-0.2 m",
             blobs(np.random.default_rng(32), 20_000, 60, (0.05, 0.2), 60, 50, False)),
            ("100,000 points, 10 blobs, sd 1-5 m",
             blobs(np.random.default_rng(33), 100_000, 10, (1.0, 5.0), 60, 50, False))]
    out = []
    for i, (name, pts) in enumerate(sets):
        path = work / f"d_points_{i}.npy"
        np.save(path, np.ascontiguousarray(pts, dtype=np.float64))
        out.append((name, path, len(pts)))
    return out


def bench_kde2d_sets(files, work, runs, rounds, n=1024):
    """Workload (d): kde2d with bandwidth selection at n^2 on each of `kde2d_sets`, grovemap
    against kde-diffusion (CPU time, medians of `runs`), with their agreement."""
    out = []
    for i, (name, path, m) in enumerate(kde2d_sets(files, work)):
        print(f"(d) kde2d, {name} ({m:,} points), {n}^2 ...", flush=True)
        g, ref, _, _ = kde2d_against_reference(path, n, runs, work / f"d_{i}_grovemap.npy",
                                               work / f"d_{i}_kde_diffusion.npy", rounds)
        row = {"set": name, "points": m, "n": n, "grovemap_kde2d": g, "kde_diffusion": ref,
               "speedup": ref["time_cpu_median_s"] / g["kde2d_cpu_median_s"]}
        for k in ("bandwidth_rel_diff_vs_reference", "max_abs_diff_vs_reference_rel_to_max"):
            row[k] = g[k]
        print(f"    CPU: grovemap {g['kde2d_cpu_median_s']*1e3:.1f} ms, kde-diffusion "
              f"{ref['time_cpu_median_s']*1e3:.1f} ms, {row['speedup']:.1f}x faster; h within "
              f"{row['bandwidth_rel_diff_vs_reference']:.1e}", flush=True)
        out.append(row)
    return out


def store_map(points, quota, grid, runs, out):
    """`grovemap bench-peer store` on the (x, y, t) rows in `points` at `quota` ("inf" for no
    bound), its kde2d map written to `out` on the truth grid `grid` = (origin, r, n, queries),
    and that map's error against the truth `grid[4]` (cell area `grid[5]`)."""
    origin, r, n, q_path, truth, cell_a = grid
    g = grovemap_json(GROVEMAP, "store", "--points", points, "--quota", quota,
                      "--queries", q_path, "--grid-origin", f"{origin[0]},{origin[1]}",
                      "--grid-resolution", r, "--grid-cells", n, "--runs", runs, "--out", out)
    return g, compare_grids(np.clip(np.load(out), 0, None), truth, cell_a)


def bench_weeds(files, work, runs):
    weeds = files["weeds"]
    report = json.loads((weeds / "report.json").read_text())
    par = report["parameters"]
    origin = par["grid_origin_m"]
    r, n = par["grid_resolution_m"], par["grid_cells_per_side"]
    truth = np.load(weeds / "truth.npy")
    obs_path = weeds / "observations.npy"
    obs = np.load(obs_path)
    rng = np.random.default_rng(11)
    side = r * n
    q = np.column_stack([rng.uniform(origin[0], origin[0] + side, 100_000),
                         rng.uniform(origin[1], origin[1] + side, 100_000)])
    q_path = work / "c_queries.npy"
    np.save(q_path, q)
    print(f"(c) weeds: {len(obs)} hits ...", flush=True)
    out = {"hits": len(obs), "grid": {"origin": origin, "resolution_m": r, "cells": n},
           "queries": len(q), "simulate_parameters": par,
           "simulate_observations": report.get("observations"), "systems": []}
    cell_a = r * r
    grid = (origin, r, n, q_path, truth, cell_a)
    for quota in ("1000", "inf"):
        g, err = store_map(obs_path, quota, grid, runs, work / f"c_grovemap_{quota}.npy")
        g["system"], g["vs_truth"] = f"grovemap_C{quota}", err
        out["systems"].append(g)
    for res in (0.1, 0.05):
        o_out = work / f"c_octomap_{res}.npy"
        o = in_worker("octomap", points=str(obs_path), queries=str(q_path), resolution=res,
                      z=0.01, runs=runs, max_queries=20_000, grid_origin=origin,
                      grid_resolution=r, grid_cells=n, out=str(o_out))
        occ = np.load(o_out)
        o["vs_truth"] = compare_grids(occ / (occ.sum() * cell_a), truth, cell_a)
        out["systems"].append(o)
    # Memory against error: the same run at other quotas (one timed run each; memory and map
    # are deterministic).
    out["quota_sweep"] = []
    for quota in (1000, 3000, 10_000, 30_000):
        g, err = store_map(obs_path, quota, grid, 1, work / f"c_sweep_{quota}.npy")
        out["quota_sweep"].append({
            "quota": quota, "store_memory_bytes": g["store_memory_bytes"],
            "bytes_per_stored": g["bytes_per_stored"], "vs_truth": err})
    g = out["systems"][0]
    for s in out["systems"][2:]:
        s["memory_ratio_octomap_over_grovemap"] = s["memory_usage_bytes"] / g["store_memory_bytes"]
        s["per_item_ratio_octomap_leaf_over_grovemap_obs"] = (
            s["bytes_per_occupied_leaf"] / g["bytes_per_stored"])
        s["query_ratio_grovemap_over_peer"] = (
            g["query_one_core_cpu_median_s"] / s["query_cpu_scaled_s"])
        s["insert_ratio_grovemap_over_peer"] = (
            g["insert_cpu_median_s"] / s["insert_cpu_median_s"])
    out["simulate_report_vs_truth"] = report.get("vs_truth")
    # The error at the scales a robot uses the map (the cautious-navigation window is 2 m x
    # 1 m): every map and the truth summed over blocks of cells.
    maps = {"grovemap_C1000": np.clip(np.load(work / "c_grovemap_1000.npy"), 0, None),
            "grovemap_Cinf": np.clip(np.load(work / "c_grovemap_inf.npy"), 0, None),
            "octomap_0.1": np.load(work / "c_octomap_0.1.npy"),
            "octomap_0.05": np.load(work / "c_octomap_0.05.npy")}
    out["vs_truth_by_block"] = []
    for b in (1, 2, 4, 8):
        t = block_sums(truth, b)
        out["vs_truth_by_block"].append({
            "block_m": b * r,
            **{k: compare_grids(block_sums(m, b), t, (b * r) ** 2)["hellinger"]
               for k, m in maps.items()}})
    out["paper_count"] = weeds_at_paper_count(obs, so_paper(report), work, origin, r, n, truth,
                                              q_path)
    return out


def so_paper(report):
    return (report.get("observations") or {}).get("paper_offered", 20129)


def block_sums(a, b):
    """`a` summed over blocks of b x b cells (a trailing part that fills no block is dropped)."""
    m = a.shape[0] // b * b
    return a[:m, :m].reshape(m // b, b, m // b, b).sum(axis=(1, 3))


def weeds_at_paper_count(obs, paper, work, origin, r, n, truth, q_path):
    """The weeds run thinned to about the paper's (and the issue's) hit count: every k-th scan
    (a laser at 10 / k Hz), k = round(hits / paper). The same memory and error comparison as
    the full run, one timed run each."""
    scan = np.rint(obs[:, 2] * 10).astype(np.int64)
    k = max(1, round(len(obs) / paper))
    sub = obs[scan % k == 0]
    path = work / "c_paper_count.npy"
    np.save(path, sub)
    print(f"(c) weeds at the paper's count: every {k}th scan, {len(sub)} hits ...", flush=True)
    out = {"every_kth_scan": k, "hits": len(sub), "paper_hits": paper, "systems": []}
    cell_a = r * r
    grid = (origin, r, n, q_path, truth, cell_a)
    for quota in ("1000", "inf"):
        g, err = store_map(path, quota, grid, 1, work / f"c_paper_grovemap_{quota}.npy")
        out["systems"].append({
            "system": f"grovemap_C{quota}", "stored": g["stored"],
            "memory_bytes": g["store_memory_bytes"], "vs_truth": err})
    for res in (0.1, 0.05):
        o_out = work / f"c_paper_octomap_{res}.npy"
        o = in_worker("octomap", points=str(path), queries=str(q_path), resolution=res,
                      z=0.01, runs=1, max_queries=1000, grid_origin=origin,
                      grid_resolution=r, grid_cells=n, out=str(o_out))
        occ = np.load(o_out)
        out["systems"].append({
            "system": f"octomap_{res}", "stored": o["occupied_leaves"],
            "memory_bytes": o["memory_usage_bytes"],
            "vs_truth": compare_grids(occ / (occ.sum() * cell_a), truth, cell_a)})
    g = out["systems"][0]["memory_bytes"]
    for s in out["systems"][2:]:
        s["memory_ratio_octomap_over_grovemap"] = s["memory_bytes"] / g
    return out


# ----------------------------------------------------------------------------------------------
# The report


def fmt_t(s):
    if s != s:
        return "-"
    if s >= 1.0:
        return f"{s:.2f} s"
    if s >= 1e-3:
        return f"{s * 1e3:.1f} ms"
    return f"{s * 1e6:.0f} µs"


def fmt_b(b):
    if b is None:
        return "-"
    b = float(b)
    for unit, k in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if b >= k:
            return f"{b / k:.2f} {unit}"
    return f"{b:.0f} B"


def fmt_e(e):
    return "-" if e != e else f"{e:.1e}"


def goal(ok):
    return "**met**" if ok else "**not met**"


def goals(res):
    """The issue's goals with the measured figures: (text, met) pairs."""
    out = []
    for row in res.get("points", []):
        sp = {p["system"]: 1.0 / p["ratio_grovemap_over_peer"] for p in row["peers"]}
        for sys_, want, name in (("sklearn_kd_rtol0", 500, "scikit-learn (kd-tree, rtol 0)"),
                                 ("scipy_gaussian_kde", 500, "SciPy gaussian_kde"),
                                 ("scipy_ckdtree_window", 5, "a SciPy cKDTree window sum")):
            out.append((f"{row['stored']:,} stored: point queries at least {want}x faster than "
                        f"{name}: {sp[sys_]:.1f}x", sp[sys_] >= want))
    for r in res.get("kde2d", []):
        if r["n"] == 1024:
            s = 1.0 / r["kde_diffusion"]["ratio_grovemap_over_peer"]
            by = r["kde_diffusion"].get("speedup_by_round", [])
            spread = (f" (each of the {len(by)} alternating rounds: "
                      f"{', '.join(f'{x:.1f}x' for x in by)})" if by else "")
            out.append((f"kde2d at 1024^2 at least 10x faster than kde-diffusion: {s:.2f}x"
                        f"{spread}", s >= 10))
    w = res.get("weeds")
    if w:
        by = {s["system"]: s for s in w["systems"]}
        g, o05, o10 = by["grovemap_C1000"], by["octomap_0.05"], by["octomap_0.1"]
        per = o05["per_item_ratio_octomap_leaf_over_grovemap_obs"]
        gu = by["grovemap_Cinf"]
        per_u = o05["bytes_per_occupied_leaf"] / gu["bytes_per_stored"]
        out.append((f"memory per stored observation at least 6x below OctoMap's per occupied "
                    f"leaf at 0.05 m: {g['bytes_per_stored']:.1f} B (C = 1000) against "
                    f"{o05['bytes_per_occupied_leaf']:.1f} B, {per:.1f}x; the unbounded store's "
                    f"{gu['bytes_per_stored']:.1f} B gives {per_u:.1f}x (OctoMap spends "
                    f"{o05['bytes_per_hit']:.1f} B per hit here, not 150: in a thin slab many "
                    "hits share a leaf)", per >= 6))
        whole = o05["memory_ratio_octomap_over_grovemap"]
        out.append((f"weeds: the whole bounded map (C = 1000, {fmt_b(g['store_memory_bytes'])}) "
                    f"at least 50x smaller than OctoMap's tree of all the hits: {whole:.1f}x at "
                    f"0.05 m ({fmt_b(o05['memory_usage_bytes'])}), "
                    f"{o10['memory_ratio_octomap_over_grovemap']:.1f}x at 0.1 m "
                    f"({fmt_b(o10['memory_usage_bytes'])})", whole >= 50))
        hg, h05, h10 = (g["vs_truth"]["hellinger"], o05["vs_truth"]["hellinger"],
                        o10["vs_truth"]["hellinger"])
        ise = [s["vs_truth"]["ise"] for s in (g, o05, o10)]
        cor = [s["vs_truth"]["correlation"] for s in (g, o05, o10)]
        out.append((f"... at comparable error against the ground truth: Hellinger distance "
                    f"{hg:.3f} (grovemap, C = 1000) against {h05:.3f} (OctoMap 0.05 m) and "
                    f"{h10:.3f} (0.1 m); met here if grovemap's is no more than 0.05 above "
                    f"OctoMap's at 0.05 m (the same order in ISE, {ise[0]:.4f} against "
                    f"{ise[1]:.4f} and {ise[2]:.4f}, and in correlation, {cor[0]:.3f} against "
                    f"{cor[1]:.3f} and {cor[2]:.3f})", hg <= h05 + 0.05))
        fit = [q for q in w.get("quota_sweep", []) if q["vs_truth"]["hellinger"] <= h05 + 0.05]
        if fit:
            q = fit[0]
            x = o05["memory_usage_bytes"] / q["store_memory_bytes"]
            out.append((f"the smallest swept quota at that error: C = {q['quota']:,} "
                        f"({fmt_b(q['store_memory_bytes'])}, Hellinger "
                        f"{q['vs_truth']['hellinger']:.3f}), {x:.1f}x smaller than OctoMap at "
                        f"0.05 m and {o10['memory_usage_bytes'] / q['store_memory_bytes']:.1f}x "
                        "at 0.1 m", x >= 50))
        pc = w.get("paper_count")
        if pc:
            by = {s["system"]: s for s in pc["systems"]}
            g, o05 = by["grovemap_C1000"], by["octomap_0.05"]
            x = o05["memory_ratio_octomap_over_grovemap"]
            hg, h05 = g["vs_truth"]["hellinger"], o05["vs_truth"]["hellinger"]
            out.append((f"at the issue's hit count (every {pc['every_kth_scan']}th scan, "
                        f"{pc['hits']:,} hits): the bounded map {x:.1f}x smaller than OctoMap's "
                        f"tree at 0.05 m ({fmt_b(o05['memory_bytes'])}), Hellinger {hg:.3f} "
                        f"against {h05:.3f}", x >= 50 and hg <= h05 + 0.05))
    return out


def summary(res):
    """The short table for the README: one line per comparison, CPU-time ratios."""
    L = ["| workload | grovemap | peer | grovemap time | peer time | grovemap/peer | max rel. error, grovemap / peer |",
         "|---|---|---|---:|---:|---:|---:|"]
    for row in res.get("points", []):
        g = row["grovemap"]
        for p in row["peers"]:
            sub = " (sub)" if p["subsampled"] else ""
            L.append(f"| (a) {row['stored']:,} stored, {row['queries']:,} queries, h = 0.3 m "
                     f"| point density, 1 core | {p['system']} | {fmt_t(g['query_cpu_scaled_s'])} "
                     f"| {fmt_t(p['query_cpu_scaled_s'])}{sub} | {p['ratio_grovemap_over_peer']:.2e} "
                     f"| {fmt_e(g['max_rel_error'])} / {fmt_e(p['max_rel_error'])} |")
    for row in res.get("kde2d", []):
        g, r, gg, ff = (row["grovemap_kde2d"], row["kde_diffusion"], row["grovemap_grid"],
                        row["kdepy_fftkde"])
        L.append(f"| (b) {row['points']:,} points, {row['n']}^2 | kde2d + bandwidth selection "
                 f"| kde-diffusion | {fmt_t(g['kde2d_cpu_median_s'])} | {fmt_t(r['time_cpu_median_s'])} "
                 f"| {r['ratio_grovemap_over_peer']:.3f} | {fmt_e(g['max_abs_error_rel_to_peak'])} / "
                 f"{fmt_e(r['max_abs_error_rel_to_peak'])} of the peak |")
        L.append(f"| (b) {row['points']:,} points, {row['n']}^2 | GridKde, fixed h "
                 f"| KDEpy FFTKDE | {fmt_t(gg['grid_cpu_median_s'])} | {fmt_t(ff['time_cpu_median_s'])} "
                 f"| {ff['ratio_grovemap_over_peer']:.3f} | {fmt_e(gg['max_abs_error_rel_to_peak'])} / "
                 f"{fmt_e(ff['max_abs_error_rel_to_peak'])} of the peak |")
    w = res.get("weeds")
    if w:
        by = {s["system"]: s for s in w["systems"]}
        g = by["grovemap_C1000"]
        for name in ("octomap_0.1", "octomap_0.05"):
            o = by[name]
            L.append(f"| (c) weeds, {w['hits']:,} hits | store C = 1000: memory | {name}: memory "
                     f"| {fmt_b(g['store_memory_bytes'])} | {fmt_b(o['memory_usage_bytes'])} "
                     f"| {1 / o['memory_ratio_octomap_over_grovemap']:.3f} "
                     f"| Hellinger vs truth {g['vs_truth']['hellinger']:.3f} / {o['vs_truth']['hellinger']:.3f} |")
            L.append(f"| (c) weeds | insertion of all hits (CPU) | {name} | {fmt_t(g['insert_cpu_median_s'])} "
                     f"| {fmt_t(o['insert_cpu_median_s'])} | {o['insert_ratio_grovemap_over_peer']:.3f} | |")
            L.append(f"| (c) weeds | {w['queries']:,} point queries (CPU) | {name} "
                     f"| {fmt_t(g['query_one_core_cpu_median_s'])} | {fmt_t(o['query_cpu_scaled_s'])} (sub) "
                     f"| {o['query_ratio_grovemap_over_peer']:.3f} | |")
    return "\n".join(L)


def round_speedups(ref):
    """A kde-diffusion measurement's speed-up of grovemap in each round, for a table's note."""
    by = ref.get("speedup_by_round")
    return f"speed-up by round: {', '.join(f'{x:.1f}x' for x in by)}" if by else ""


def write_report(res, out_dir, command):
    out_dir.mkdir(parents=True, exist_ok=True)
    res["command"] = command
    res["goals"] = [{"goal": t, "met": bool(ok)} for t, ok in goals(res)]
    (out_dir / "peers.json").write_text(json.dumps(res, indent=1) + "\n")
    L = []
    m = res["machine"]
    L.append("# grovemap against peers")
    L.append("")
    L.append(f"Made by `{command}` on {m['date']} ({m['cpus']} CPUs"
             f"{' (' + m['cpu_model'] + ')' if m.get('cpu_model') else ''} shared with other jobs, "
             f"{m['platform']}; load average {m['loadavg']} at the start) in "
             f"{res['wall_s'] / 60:.1f} min; every figure, with every run's wall and CPU "
             "time, is in `peers.json`.")
    for mr in res.get("merged_runs", []):
        L.append("")
        letter = {k: w for w, k in WORKLOADS.items()}
        which = ", ".join(f"({letter[k]})" if k in letter else k for k in mr["replaced"])
        L.append(f"Workload(s) {which} were then run by `{mr['command']}` on "
                 f"{mr['machine']['date']} (load average {mr['machine']['loadavg']}) and "
                 f"put here{'; ' + mr['note'] + '.' if mr.get('note') else '.'}")
    L.append("")
    rounds = (f" (kde2d against kde-diffusion, (b) and (d): of {res['rounds']} alternating "
              f"rounds of {res['runs']} runs each, grovemap's process then the reference's, so "
              "that a change of the host's speed falls on both)" if res.get("rounds") else "")
    L.append(f"- Times are medians of {res['runs']} runs{rounds}. **Ratios are grovemap's time over "
             "the peer's, in process CPU time** (all threads; below 1: grovemap is faster): "
             "on this shared machine the wall-clock time of the same run varies several-fold "
             "with the other jobs' load, the CPU time much less. Wall-clock medians are given "
             "beside them.")
    L.append("- *Memory* is the peak resident set above the process's resident set after "
             "reading the inputs; *structure* is the data structure's own size where the "
             "library reports it (grovemap's `memory_bytes`, scikit-learn's tree arrays, "
             "gaussian_kde's data, OctoMap's `memoryUsage()`).")
    L.append(f"- *Max rel. error* is against an exact brute-force sum in numpy (float64, every "
             "stored point, no window), on a random subsample of the queries or cells, where "
             f"the exact density is above {THRESH:g} of its peak; *max err/peak* is the "
             "largest absolute error over the same points divided by the peak density.")
    L.append("")
    L.append("## Summary")
    L.append("")
    L.append(summary(res))
    L.append("")
    L.append("## (a) Point densities, h = 0.3 m")
    L.append("")
    L.append(f"Stored points: 40 Gaussian blobs over 60 m x 50 m; {res['points'][0]['queries']:,} "
             "queries uniform over the same area. grovemap: an unbounded store, window "
             f"radius {RADIUS:.2f} h (truncation at 1e-9 of the kernel peak), timed on one core "
             "(`KdeSnapshot::new` then its `density_many` on this thread, the build included; "
             "the all-cores batch `Kde::density_many`, wall clock, is "
             "in the notes). The peers run on one core too. *sub*: timed on the stated number "
             "of queries (a prefix of the i.i.d. queries) and scaled to all of them.")
    L.append("")
    L.append("| stored | system | CPU time, all queries | wall | timed queries | ratio grovemap/peer | memory | structure | max rel. error | max err/peak |")
    L.append("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for row in res["points"]:
        g = row["grovemap"]
        sub = " (sub)" if g["subsampled"] else ""
        L.append(f"| {row['stored']:,} | grovemap | {fmt_t(g['query_cpu_scaled_s'])}{sub} "
                 f"| {fmt_t(g['query_scaled_s'])} | {g['timed_queries']:,} | 1 "
                 f"| {fmt_b(g['rss_peak_above_baseline_bytes'])} | {fmt_b(g['store_memory_bytes'])} "
                 f"| {fmt_e(g['max_rel_error'])} | {fmt_e(g['max_abs_error_rel_to_peak'])} |")
        for p in row["peers"]:
            sub = " (sub)" if p["subsampled"] else ""
            L.append(f"| {row['stored']:,} | {p['system']} | {fmt_t(p['query_cpu_scaled_s'])}{sub} "
                     f"| {fmt_t(p['query_scaled_s'])} | {p['timed_queries']:,} "
                     f"| {p['ratio_grovemap_over_peer']:.2e} "
                     f"| {fmt_b(p['rss_peak_above_baseline_bytes'])} | {fmt_b(p['structure_bytes'])} "
                     f"| {fmt_e(p['max_rel_error'])} | {fmt_e(p['max_abs_error_rel_to_peak'])} |")
    L.append("")
    notes = "; ".join(
        f"{r['stored']:,} stored: all cores {fmt_t(r['grovemap']['query_all_cores_scaled_s'])} "
        f"wall for all queries, build {fmt_t(r['grovemap']['build_median_s'])}"
        for r in res["points"])
    L.append(f"Notes: accuracy on the first {res['points'][0]['accuracy_queries']} (10^4 stored) "
             f"and {res['points'][-1]['accuracy_queries']} (10^6 stored) queries. grovemap {notes}. "
             "The cKDTree peer is a `sparse_distance_matrix` between a tree of 2000 queries and "
             "the stored tree, at the same radius, then `exp` and `np.add.at` (the fastest "
             "vectorised window sum we know); gaussian_kde has H fixed by overriding "
             "`_compute_covariance`; scikit-learn works on coordinates divided by h with "
             "bandwidth 1.")
    L.append("")
    L.append("## (b) Whole maps on 10^5 points (issue 3, section 5)")
    L.append("")
    L.append("kde2d with Botev's bandwidth selection on n x n cells over Botev's default limits "
             "(grovemap's `kde2d` against `kde-diffusion`); then a fixed bandwidth (the one "
             "grovemap selected) on an n x n grid of square cells over the same limits "
             "(grovemap's `GridKde`, linear binning and separable convolution, against KDEpy's "
             "`FFTKDE`). Errors against the exact Gaussian KDE with each system's own "
             "bandwidth at 2000 random cell centres (kde-diffusion returns the left cell edges "
             "as its `grid`; its values belong to the cell centres, where both are checked). "
             "Binning on cells not much smaller than h makes the relative error in the tails "
             "large for every grid method; the error relative to the peak is the meaningful "
             "figure there.")
    L.append("")
    L.append("| n | system | CPU time | wall | ratio grovemap/peer | memory | max rel. error | max err/peak | note |")
    L.append("|---:|---|---:|---:|---:|---:|---:|---:|---|")
    for row in res["kde2d"]:
        g, r, gg, ff = (row["grovemap_kde2d"], row["kde_diffusion"], row["grovemap_grid"],
                        row["kdepy_fftkde"])
        L.append(f"| {row['n']} | grovemap kde2d | {fmt_t(g['kde2d_cpu_median_s'])} "
                 f"| {fmt_t(g['kde2d_median_s'])} | 1 "
                 f"| {fmt_b(g['rss_peak_above_baseline_bytes'])} | {fmt_e(g['max_rel_error'])} "
                 f"| {fmt_e(g['max_abs_error_rel_to_peak'])} "
                 f"| h = ({g['bandwidth_m'][0]:.4f}, {g['bandwidth_m'][1]:.4f}) m; against "
                 f"kde-diffusion: h within {g['bandwidth_rel_diff_vs_reference']:.1e}, grid within "
                 f"{g['max_abs_diff_vs_reference_rel_to_max']:.1e} of its max |")
        L.append(f"| {row['n']} | kde-diffusion | {fmt_t(r['time_cpu_median_s'])} "
                 f"| {fmt_t(r['time_median_s'])} "
                 f"| {r['ratio_grovemap_over_peer']:.3f} | {fmt_b(r['rss_peak_above_baseline_bytes'])} "
                 f"| {fmt_e(r['max_rel_error'])} | {fmt_e(r['max_abs_error_rel_to_peak'])} "
                 f"| {round_speedups(r)} |")
        L.append(f"| {row['n']} | grovemap GridKde (fixed h) | {fmt_t(gg['grid_cpu_median_s'])} "
                 f"| {fmt_t(gg['grid_median_s'])} | 1 "
                 f"| {fmt_b(gg['rss_peak_above_baseline_bytes'])} | {fmt_e(gg['max_rel_error'])} "
                 f"| {fmt_e(gg['max_abs_error_rel_to_peak'])} | cell {gg['resolution_m']:.3f} m |")
        L.append(f"| {row['n']} | KDEpy FFTKDE (fixed h) | {fmt_t(ff['time_cpu_median_s'])} "
                 f"| {fmt_t(ff['time_median_s'])} "
                 f"| {ff['ratio_grovemap_over_peer']:.3f} | {fmt_b(ff['rss_peak_above_baseline_bytes'])} "
                 f"| {fmt_e(ff['max_rel_error'])} | {fmt_e(ff['max_abs_error_rel_to_peak'])} | |")
    L.append("")
    w = res["weeds"]
    so = w.get("simulate_observations") or {}
    L.append("## (c) The weeds scenario: bounded store against OctoMap")
    L.append("")
    L.append(f"`grovemap simulate weeds` (the paper's Section 6.1 run, seed "
             f"{w['simulate_parameters'].get('seed')}): {w['hits']:,} out-of-structure hits "
             f"over the grove (the paper reports {so.get('paper_offered', 20129):,}; this "
             "simulator's laser and path give more). grovemap: the hits offered scan by scan "
             "(one sampling period per time stamp) to a store at C = 1000 and, for reference, "
             "to an unbounded one; the map is kde2d on the report's truth grid "
             f"({w['grid']['cells']}^2 cells of {w['grid']['resolution_m']:.3f} m). OctoMap "
             "(pyoctomap's `OcTree`): the same hits as occupied updates (`updateNodes`) in one "
             "thin slab (z = 0.01 m), without ray casting (the sensor origins are not in the "
             "file; free-space updates would only add nodes, so this is OctoMap's smallest "
             "tree), memory from `memoryUsage()`; its map is the area of the occupied leaves "
             f"per truth cell. Point queries: {w['queries']:,} uniform points over the grid; "
             "grovemap's density on one core (kde2d's bandwidth), OctoMap's `search` + "
             "`getOccupancy` called from Python (timed on 20,000 and scaled; most of that is "
             "the binding's per-call cost). Errors against the true weed density on the truth "
             "grid: Hellinger distance of the two normalised (0 = equal) and Pearson "
             "correlation.")
    L.append("")
    L.append("| system | stored items | memory (structure) | bytes per item | insertion (CPU) | point queries (CPU) | Hellinger vs truth | correlation vs truth |")
    L.append("|---|---:|---:|---:|---:|---:|---:|---:|")
    for s in w["systems"]:
        if s["system"].startswith("grovemap"):
            L.append(f"| {s['system']} | {s['stored']:,} observations | {fmt_b(s['store_memory_bytes'])} "
                     f"| {s['bytes_per_stored']:.1f} | {fmt_t(s['insert_cpu_median_s'])} "
                     f"| {fmt_t(s['query_one_core_cpu_median_s'])} | {s['vs_truth']['hellinger']:.3f} "
                     f"| {s['vs_truth']['correlation']:.3f} |")
        else:
            L.append(f"| {s['system']} | {s['occupied_leaves']:,} occupied leaves ({s['nodes']:,} nodes) "
                     f"| {fmt_b(s['memory_usage_bytes'])} | {s['bytes_per_occupied_leaf']:.1f} "
                     f"| {fmt_t(s['insert_cpu_median_s'])} | {fmt_t(s['query_cpu_scaled_s'])} (sub) "
                     f"| {s['vs_truth']['hellinger']:.3f} | {s['vs_truth']['correlation']:.3f} |")
    sweep = w.get("quota_sweep")
    if sweep:
        by = {s["system"]: s for s in w["systems"]}
        o05, o10 = by["octomap_0.05"], by["octomap_0.1"]
        L.append("")
        L.append("Memory against error: the same hits offered to stores of other quotas, each "
                 "map kde2d on the truth grid as above, against OctoMap's trees.")
        L.append("")
        L.append("| quota C | memory | bytes per observation | Hellinger vs truth "
                 "| OctoMap 0.05 m / grovemap | OctoMap 0.1 m / grovemap |")
        L.append("|---:|---:|---:|---:|---:|---:|")
        for q in sweep:
            L.append(f"| {q['quota']:,} | {fmt_b(q['store_memory_bytes'])} "
                     f"| {q['bytes_per_stored']:.1f} | {q['vs_truth']['hellinger']:.3f} "
                     f"| {o05['memory_usage_bytes'] / q['store_memory_bytes']:.1f}x "
                     f"| {o10['memory_usage_bytes'] / q['store_memory_bytes']:.1f}x |")
        L.append(f"| OctoMap 0.05 m / 0.1 m | | | {o05['vs_truth']['hellinger']:.3f} / "
                 f"{o10['vs_truth']['hellinger']:.3f} | | |")
    blocks = w.get("vs_truth_by_block")
    if blocks:
        names = [k for k in blocks[0] if k != "block_m"]
        L.append("")
        L.append("The same maps and the truth summed over square blocks of cells (the "
                 "cautious-navigation window is 2 m x 1 m): Hellinger distance to the truth.")
        L.append("")
        L.append("| block | " + " | ".join(names) + " |")
        L.append("|---:|" + "---:|" * len(names))
        for b in blocks:
            L.append(f"| {b['block_m']:.2f} m | " + " | ".join(f"{b[k]:.3f}" for k in names) + " |")
    pc = w.get("paper_count")
    if pc:
        L.append("")
        L.append(f"At the paper's and the issue's hit count: the same run's every "
                 f"{pc['every_kth_scan']}th scan (a laser at {10 / pc['every_kth_scan']:.2f} Hz), "
                 f"{pc['hits']:,} hits (the paper: {pc['paper_hits']:,}), one run each.")
        L.append("")
        L.append("| system | stored items | memory (structure) | OctoMap / grovemap C = 1000 "
                 "| Hellinger vs truth | correlation vs truth |")
        L.append("|---|---:|---:|---:|---:|---:|")
        for s in pc["systems"]:
            ratio = s.get("memory_ratio_octomap_over_grovemap")
            L.append(f"| {s['system']} | {s['stored']:,} | {fmt_b(s['memory_bytes'])} "
                     f"| {f'{ratio:.1f}x' if ratio else ''} | {s['vs_truth']['hellinger']:.3f} "
                     f"| {s['vs_truth']['correlation']:.3f} |")
    sets = res.get("kde2d_sets")
    if sets:
        L.append("")
        L.append(f"## (d) kde2d at {sets[0]['n']}^2 on other point sets")
        L.append("")
        L.append("How (b)'s ratio at the goal's size depends on the data: the same measurement "
                 "(bandwidth selection and density over Botev's default limits, CPU time, "
                 "grovemap on one thread) on the weeds run's hits, on a uniform 1000 of them "
                 "(what the bounded store of C = 1000 holds) and on seeded blob mixtures. Both "
                 "systems take more root-finding steps on some sets than on others (each step "
                 "a pass over the spectrum for kde-diffusion, a sweep or a series evaluation "
                 "for grovemap), so both times change with the data.")
        L.append("")
        L.append("| point set | points | grovemap CPU | kde-diffusion CPU | kde-diffusion / grovemap "
                 "| by round | h (m) | h within | grid within (of max) |")
        L.append("|---|---:|---:|---:|---:|---|---|---:|---:|")
        for r in sets:
            g, ref = r["grovemap_kde2d"], r["kde_diffusion"]
            L.append(f"| {r['set']} | {r['points']:,} | {fmt_t(g['kde2d_cpu_median_s'])} "
                     f"| {fmt_t(ref['time_cpu_median_s'])} | {r['speedup']:.1f}x "
                     f"| {', '.join(f'{x:.1f}x' for x in ref.get('speedup_by_round', []))} "
                     f"| ({g['bandwidth_m'][0]:.4f}, {g['bandwidth_m'][1]:.4f}) "
                     f"| {r['bandwidth_rel_diff_vs_reference']:.1e} "
                     f"| {r['max_abs_diff_vs_reference_rel_to_max']:.1e} |")
    L.append("")
    L.append("## Goals (issue 8, section 2; issue 3, section 5)")
    L.append("")
    for t, ok in goals(res):
        L.append(f"- {t}: {goal(ok)}.")
    L.append("")
    L.append("Versions: " + ", ".join(f"{k} {v}" for k, v in res["versions"].items()) + ".")
    L.append("")
    (out_dir / "peers.md").write_text("\n".join(L))


def versions():
    import importlib.metadata as md

    v = {"python": platform.python_version()}
    for p in ("numpy", "scipy", "scikit-learn", "kde-diffusion", "KDEpy", "pyoctomap"):
        v[p] = md.version(p)
    return v


GROVEMAP = None

# Each workload's letter (`--only`) and its key in peers.json.
WORKLOADS = {"a": "points", "b": "kde2d", "c": "weeds", "d": "kde2d_sets"}


def cpu_model():
    """The CPU's model name from /proc/cpuinfo (Linux), or None: ratios against the peers
    differ between machines (kde2d at 1024^2: 7.95x on one, 12.6x on another, same day)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def main():
    global GROVEMAP
    if len(sys.argv) == 3 and sys.argv[1] == "--worker":
        spec = json.loads(sys.argv[2])
        print(json.dumps(WORKERS[spec.pop("kind")](spec)))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", type=float, default=1.0,
                    help="multiply the 10^6 stored points, the 10^6 queries and the 10^5 kde2d "
                         "points by this (<= 1)")
    ap.add_argument("--runs", type=int, default=3, help="timed runs per measurement")
    ap.add_argument("--rounds", type=int, default=3,
                    help="kde2d against kde-diffusion ((b), (d)): alternating rounds of --runs "
                         "runs each")
    ap.add_argument("--budget", type=float, default=3.0,
                    help="seconds per timed run of a slow peer (its query subsample is sized to it)")
    ap.add_argument("--only", default=",".join(WORKLOADS),
                    help="workloads to run: " + ", ".join(WORKLOADS))
    ap.add_argument("--work", type=Path, default=HERE / "work")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "bench")
    ap.add_argument("--grovemap", type=Path, default=ROOT / "target" / "release" / "grovemap")
    ap.add_argument("--merge", action="store_true",
                    help="with --only: replace those workloads in the existing OUT/peers.json")
    ap.add_argument("--note", default="",
                    help="with --merge: what changed since the replaced run, for the report")
    ap.add_argument("--from-json", type=Path,
                    help="only rewrite peers.md (and the summary) from this peers.json")
    a = ap.parse_args()
    if a.from_json:
        res = json.loads(a.from_json.read_text())
        write_report(res, a.out, res.get("command", "tools/bench/run.py"))
        print(summary(res))
        return
    GROVEMAP = str(a.grovemap)
    if not a.grovemap.exists():
        sys.exit(f"{a.grovemap} not found: run tools/bench/setup.sh (cargo build --release -p grovemap-cli)")
    only = set(a.only.split(","))
    started = time.time()
    res = {
        "machine": {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                    "cpus": os.cpu_count(), "cpu_model": cpu_model(),
                    "platform": platform.platform(),
                    "loadavg": " ".join(f"{x:.1f}" for x in os.getloadavg())},
        "runs": a.runs, "rounds": a.rounds, "scale": a.scale, "versions": versions(),
        "grovemap_binary": str(a.grovemap),
    }
    files = make_workloads(a.work, a.scale, GROVEMAP)
    if "a" in only:
        res["points"] = bench_points(files, a.work, a.runs, a.budget, a.scale)
    if "b" in only:
        res["kde2d"] = bench_kde2d(files, a.work, a.runs, a.rounds, (256, 512, 1024))
    if "c" in only:
        res["weeds"] = bench_weeds(files, a.work, a.runs)
    if "d" in only:
        res["kde2d_sets"] = bench_kde2d_sets(files, a.work, a.runs, a.rounds)
    res["wall_s"] = time.time() - started
    # The command as typed, but for --note's text (the report gives it on its own).
    argv = list(sys.argv[1:])
    if "--note" in argv:
        k = argv.index("--note")
        argv[k + 1:k + 2] = ["..."]
    argv = [x for x in argv if not x.startswith("--note=")]
    cmd = "tools/bench/run.py" + "".join(f" {x}" for x in argv)
    if a.merge and (a.out / "peers.json").exists():
        old = json.loads((a.out / "peers.json").read_text())
        prev = old.get("command", "tools/bench/run.py")
        replaced = sorted(k for k in WORKLOADS.values() if k in res)
        for k in replaced:
            old[k] = res[k]
        # An earlier merge whose workloads this one replaces has no figure left here.
        old["merged_runs"] = [m for m in old.get("merged_runs", [])
                              if not set(m["replaced"]) <= set(replaced)]
        old["merged_runs"].append(
            {"command": cmd, "machine": res["machine"], "wall_s": res["wall_s"],
             "replaced": replaced,
             **({"note": a.note} if a.note else {})})
        old["versions"] = res["versions"]
        write_report(old, a.out, prev)
        print(summary(old))
        print(f"merged into {a.out / 'peers.json'} in {res['wall_s']:.0f} s")
    elif only == set(WORKLOADS):
        write_report(res, a.out, cmd)
        print(summary(res))
        print(f"wrote {a.out / 'peers.md'} and {a.out / 'peers.json'} in {res['wall_s']:.0f} s")
    else:
        a.work.mkdir(parents=True, exist_ok=True)
        (a.work / "partial.json").write_text(json.dumps(res, indent=1))
        print(f"partial run: wrote {a.work / 'partial.json'} in {res['wall_s']:.0f} s")


if __name__ == "__main__":
    main()
