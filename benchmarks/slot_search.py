"""solve_slot against the best of 16 coordinate searches, and its speed (docs/slot.md).

The reference at each position: from each of 16 random arrays, every antenna in turn over a
41-point grid of its free interval (the others fixed, the beams solved for every candidate),
3 sweeps; the best of the 16.  It costs about 0.5 s a position and is cached in ``--cache``.

    python benchmarks/slot_search.py --positions 200 --cache /tmp/slot-ref     # quality (and the reference)
    python benchmarks/slot_search.py --speed                                   # ms per position, one core (N, disc)

One BLAS thread and one core, as stated in the output.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import uavma  # noqa: E402
from uavma.model.system import SystemModel  # noqa: E402
from uavma.solvers.beams import BeamSolver  # noqa: E402
from uavma.solvers.slot import SlotSearch, SlotSolver, start_arrays  # noqa: E402

SCENARIOS = {
    "preset": {},
    "ula, 6 antennas, L = 1.25 m": {"radio.steering": "ula", "radio.antennas": 6, "radio.array_length": 1.25},
    "5 nodes, Warden in the middle, 4 antennas": {
        "scenario.iot_nodes": [[60, 60], [240, 80], [120, 200], [250, 250], [40, 260]],
        "scenario.warden": [150, 150], "scenario.covert_user": [200, 200], "radio.antennas": 4},
    "8 antennas, L = 2 m": {"radio.antennas": 8, "radio.array_length": 2.0},
}


def coordinate_search(config: uavma.Config, xy: np.ndarray, starts: np.ndarray, points: int = 41,
                      sweeps: int = 3) -> tuple[np.ndarray, float]:
    system = SystemModel.from_config(config)
    solver = BeamSolver.from_system(system, config.reward)
    half, length = system.wavelength / 2, system.array_length
    x = starts.copy()
    rows, n = x.shape

    def values(arrays: np.ndarray) -> np.ndarray:
        q = np.broadcast_to(xy, (*arrays.shape[:-1], 2)).reshape(-1, 2)
        return solver(system, q, arrays.reshape(-1, n)).value.reshape(arrays.shape[:-1])

    value = values(x)
    for _ in range(sweeps):
        for j in range(n):
            lo = x[:, j - 1] + half if j > 0 else np.zeros(rows)
            hi = x[:, j + 1] - half if j < n - 1 else np.full(rows, length)
            candidates = np.repeat(x[:, None, :], points + 1, axis=1)
            candidates[:, :points, j] = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, points)
            found = values(candidates)
            best = np.argmax(found, axis=-1)
            x, value = candidates[np.arange(rows), best], found[np.arange(rows), best]
    k = int(np.argmax(value))
    return x[k], float(value[k])


def reference(name: str, config: uavma.Config, positions: int, seed: int, cache: Path | None) -> tuple[np.ndarray, ...]:
    file = cache / f"{name.split(',')[0].replace(' ', '_')}_{positions}_{seed}.npz" if cache else None
    if file is not None and file.exists():
        with np.load(file) as data:
            return data["xy"], data["value"]
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(seed)
    xy = rng.uniform(system.lo, system.hi, (positions, 2))
    value = np.empty(positions)
    for p in range(positions):
        starts = start_arrays(system.num_antennas, system.wavelength, system.array_length, 16 + system.num_antennas + 1,
                              seed=1000 + p)[system.num_antennas + 1:]  # the random ones only
        value[p] = coordinate_search(config, xy[p], starts)[1]
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        np.savez(file, xy=xy, value=value)
    return xy, value


def quality(positions: int, seed: int, cache: Path | None, search: SlotSearch) -> None:
    print(f"solve_slot / best of 16 coordinate searches, {positions} random positions per scenario (seed {seed});")
    print(f"  {search}")
    for name, overrides in SCENARIOS.items():
        config = uavma.Config().with_overrides(overrides)
        xy, ref = reference(name, config, positions, seed, cache)
        system = SystemModel.from_config(config)
        found = SlotSolver.from_system(system, config.reward, search)(system, xy).value
        r = found / ref
        print(f"  {name:45s} mean {r.mean():.4f}  worst {r.min():.4f}  5th percentile {np.percentile(r, 5):.4f}  "
              f"above the reference at {int((r > 1).sum())} of {positions}")


def _timed(call, rounds: int) -> float:
    """The median of ``rounds`` timings of ``call()``, s."""
    times = []
    for _ in range(rounds):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


SPEED_CASES = {
    "preset (N = 5)": {},
    "N = 8, L = 1.5 m": {"radio.antennas": 8, "radio.array_length": 1.5},
    "N = 16, L = 4 m": {"radio.antennas": 16, "radio.array_length": 4.0},
    "preset, Warden's disc 10 m": {"scenario.warden_radius": 10.0},
    "preset, Warden's disc 20 m": {"scenario.warden_radius": 20.0},
    "preset, Warden's disc 30 m": {"scenario.warden_radius": 30.0},
}


def speed(repeats: int, search: SlotSearch) -> None:
    """ms per position of solve_slot and of solve_beams (at the ULA), one position per call and in
    batches, on one core: the issue's targets read against these lines."""
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    print(f"ms per position, one core, one BLAS thread ({os.cpu_count()} CPUs visible), median of repeats")
    print(f"{'case':30s} {'solve_slot single':>18s} {'batch':>8s} {'solve_beams single':>19s} {'batch':>8s}")
    for name, overrides in SPEED_CASES.items():
        config = uavma.Config().with_overrides(overrides)
        system = SystemModel.from_config(config)
        slot = SlotSolver.from_system(system, config.reward, search)
        beams = BeamSolver.from_system(system, config.reward)
        rng = np.random.default_rng(0)
        xy = rng.uniform(0, 300, (256, 2))
        ula = np.broadcast_to(start_arrays(system.num_antennas, system.wavelength, system.array_length, 1)[0],
                              (len(xy), system.num_antennas))
        slot(system, xy[:2]), beams(system, xy[:2], ula[:2])  # compile or load the kernels
        one = [_timed(lambda i=i: slot(system, xy[i:i + 1]), 1) for i in range(20 * repeats)]
        batch = _timed(lambda: slot(system, xy), repeats) / len(xy)
        one_b = [_timed(lambda i=i: beams(system, xy[i:i + 1], ula[i:i + 1]), 1) for i in range(20 * repeats)]
        batch_b = _timed(lambda: beams(system, xy, ula), repeats) / len(xy)
        print(f"{name:30s} {1e3 * np.median(one):18.3f} {1e3 * batch:8.3f} {1e3 * np.median(one_b):19.3f} "
              f"{1e3 * batch_b:8.3f}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--positions", type=int, default=100)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--cache", type=Path, default=None, help="folder for the reference values")
    parser.add_argument("--speed", action="store_true", help="time solve_slot instead")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--search", nargs="*", default=[], metavar="KEY=VALUE",
                        help="SlotSearch fields other than the defaults, e.g. starts=24")
    args = parser.parse_args()
    search = SlotSearch(**{k: int(v) for k, v in (item.split("=") for item in args.search)})
    if args.speed:
        speed(args.repeats, search)
    else:
        quality(args.positions, args.seed, args.cache, search)


if __name__ == "__main__":
    main()
