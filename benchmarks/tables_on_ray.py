"""The experts' dataset and the global Planner's slot table in local worker processes and as Ray
tasks on a local instance: wall time, the rate per worker, and whether the results are equal bit
for bit (docs/cluster.md).

Usage::

    python benchmarks/tables_on_ray.py [--layouts 8] [--workers 2] [--grid 2.5]

Each measurement starts from an empty folder (nothing reused).  The kernels are compiled (or
loaded) in this process before the clock starts; the local workers and Ray's load them from numba's
on-disk cache at their first chunk, which the timings include.  One BLAS thread per worker.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads: one thread per worker
import numpy as np  # noqa: E402

import uavma  # noqa: E402
from uavma.imitation import expert_data  # noqa: E402
from uavma.planner.table import grid_table  # noqa: E402


def _timed(call):  # noqa: ANN001, ANN202
    t0 = time.perf_counter()
    out = call()
    return out, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=int, default=8, help="training layouts of the dataset (5 m grid)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--grid", type=float, default=2.5, help="the preset's Planner table grid, m")
    args = parser.parse_args()
    import ray

    config = uavma.Config()
    grid_table(config, "full", 20.0, None, 1, progress=False)  # compile (or load) the kernels here
    w = args.workers
    print(f"{w} workers, {os.cpu_count()} CPUs visible; wall s, and per worker: layouts or cells per s")
    with tempfile.TemporaryDirectory() as tmp:
        for backend in ("local", "ray"):
            if backend == "ray":
                ray.init(num_cpus=w, include_dashboard=False, log_to_driver=False)
            try:
                data, s = _timed(lambda b=backend: expert_data(config, args.layouts, Path(tmp) / f"data-{b}",
                                                               workers=w, progress=False, backend=b))
                print(f"dataset, {args.layouts} layouts, {backend:5s}: {s:7.1f} s, "
                      f"{args.layouts / s / w:.3f} layouts/s per worker", flush=True)
                table, s2 = _timed(lambda b=backend: grid_table(config, "full", args.grid, Path(tmp) / f"plan-{b}",
                                                                w, progress=False, backend=b))
                print(f"table, preset {args.grid:g} m ({table.wanted.sum()} cells), {backend:5s}: {s2:7.1f} s, "
                      f"{table.wanted.sum() / s2 / w:.1f} cells/s per worker", flush=True)
            finally:
                if backend == "ray":
                    ray.shutdown()
            if backend == "local":
                reference = (data.g, table.g)
            else:
                same = all(np.array_equal(a, b) for a, b in zip(reference[0], data.g, strict=True))
                print(f"equal bit for bit: dataset {same}, table {np.array_equal(reference[1], table.g)}")


if __name__ == "__main__":
    main()
