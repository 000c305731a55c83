"""solve_beams over the Warden's disc against the tests' independent multi-start solve.

Usage: ``python benchmarks/warden_disc_beams.py [--cases 60] [--seed 0]`` (about 20 min on one
core: the reference is the slow part; one BLAS thread, set here).  Random slots as in
tests/test_beams.py (random layout, UAV position and antennas), radius 15 or 25 m, N = 4..8,
``paper`` and ``ula`` steering; prints one line per slot (ours / reference, the open certificate,
our time) and the distribution.  The
numbers in docs/beams.md come from the defaults.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy loads: the times are for one thread
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_beams import _config, _reference, _slots, _value  # noqa: E402  (the tests' own reference)

from uavma.model.system import SystemModel  # noqa: E402
from uavma.solvers.beams import BeamSolver  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=60)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    ratios = []
    for i in range(args.cases):
        seed, n = int(rng.integers(10**6)), int(rng.integers(4, 9))
        steering, radius = ["paper", "ula"][i % 2], float(rng.choice([15.0, 25.0]))
        config = _config(seed, n, steering, radius)
        uav_xy, antenna_x = _slots(config, 1, seed)
        t0 = time.perf_counter()
        sol = BeamSolver.from_config(config)(SystemModel.from_config(config), uav_xy, antenna_x)
        wall = time.perf_counter() - t0
        ours = float(_value(config, uav_xy, antenna_x, sol.w_c, sol.w_e)[0])
        w_c, w_e = _reference(config, uav_xy[0], antenna_x[0])
        ratio = ours / float(_value(config, uav_xy[0], antenna_x[0], w_c, w_e))
        ratios.append(ratio)
        gap = (sol.bound[0] - ours) / sol.bound[0]
        print(f"{seed} N={n} {steering} r={radius:.0f} m: ours/reference {ratio:.5f}, open certificate {gap:.1e}, "
              f"{wall:.2f} s", flush=True)
    r = np.array(ratios)
    print(f"{len(r)} slots: median {np.median(r):.5f}, within 0.5 %: {(r >= 0.995).sum()}, worst {r.min():.5f}")


if __name__ == "__main__":
    main()
