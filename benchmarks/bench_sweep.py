"""Sweep throughput, locally and on a Dask LocalCluster with 2 workers, in one run.

Run as ``python benchmarks/bench_sweep.py`` (``--points N`` for the size of the 3R
amplitude-phase grid, default 32 x 32). Prints points per second and the ratio of the
cluster run to the local one; both results are compared point by point. Then a local sweep of
``--large`` x ``--large`` points (default 317 x 317, about 1e5) to NetCDF, with the accuracy of
sampled points against a reference.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from semidamp.studies import sweep


def study(n: int, chunk: int = 64, rtol: float = 1e-6) -> dict:
    return {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25},
            "solver": {"rtol": rtol, "tolerance": rtol},
            "sweep": {"activity.phase_deg": {"start": 0, "stop": 360 * (n - 1) / n, "num": n},
                      "activity.amplitude": {"start": 0.02, "stop": 0.5, "num": n}, "chunk": chunk}}


def large_accuracy(dataset, n: int) -> float:
    """The worst harmonic error (of the peak force) of 8 points of the large sweep."""
    import semidamp as sd
    from semidamp.solvers import TimeMarching

    spec = study(n)
    worst = 0.0
    for flat in np.random.default_rng(2).choice(n * n, 8, replace=False):
        i, j = np.unravel_index(flat, (n, n))
        phase = float(dataset["activity.phase_deg"][i])
        amplitude = float(dataset["activity.amplitude"][j])
        case = {"activity": dict(spec["activity"], phase_deg=phase, amplitude=amplitude)}
        ref = TimeMarching(rtol=1e-12, tolerance=1e-12).solve(sd.load_case(case).model()).summary(8)
        point = dataset.isel({"activity.phase_deg": i, "activity.amplitude": j})
        error = max(np.max(np.abs(point["force_cos"].values - ref.harmonics.cos)),
                    np.max(np.abs(point["force_sin"].values - ref.harmonics.sin)))
        worst = max(worst, error / ref.peak_force)
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=32, help="points per axis")
    parser.add_argument("--large", type=int, default=317, help="points per axis of the large local sweep (0: none)")
    args = parser.parse_args()
    spec = study(args.points)
    size = args.points**2
    sweep(study(4))  # warm the compile cache
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        local = sweep(spec, Path(folder) / "local.nc")
        local_s = time.perf_counter() - start
        from distributed import Client, LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            # every worker loads the kernels once: chunks of 2 points make a task for each
            sweep(study(4, chunk=2), executor=client)
            start = time.perf_counter()
            remote = sweep(spec, Path(folder) / "cluster.nc", executor=client)
            cluster_s = time.perf_counter() - start
        if args.large:
            # at rtol 1e-4, the loosest that keeps the harmonics within 1e-6 of the peak force on
            # this grid (bench_periodic.py); checked below on sampled points
            start = time.perf_counter()
            big = sweep(study(args.large, rtol=1e-4), Path(folder) / "large.nc")
            large_s = time.perf_counter() - start
            failed = int((big["message"] != "ok").sum())
            worst = large_accuracy(big, args.large)
    same = all(np.array_equal(local[v].values, remote[v].values) for v in ("force_cos", "force_sin", "peak_force"))
    print("| run | points | s | points / s |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| local threads (all cores), checkpointed | {size} | {local_s:.2f} | {size / local_s:.0f} |")
    print(f"| Dask LocalCluster, 2 workers, checkpointed | {size} | {cluster_s:.2f} | {size / cluster_s:.0f} |")
    if args.large:
        n = args.large**2
        print(f"| local threads, to NetCDF, {args.large} x {args.large} | {n} | {large_s:.2f} | {n / large_s:.0f} |")
        print(f"\nlarge sweep: {failed} failed points, max harmonic error / peak on 8 sampled points {worst:.1e} "
              "(against SciPy DOP853 marching at rtol 1e-12); target for 1e5 points: well under 60 s")
    print(f"\ncluster / local throughput: {local_s / cluster_s:.2f}; identical results: {same}")


if __name__ == "__main__":
    main()
