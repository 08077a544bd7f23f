"""Wall time of sasc.sweep locally and on LocalClusters of 1 and 2 single-threaded worker processes,
against the C++ time inside the cells: one parseable line per case, median/min/max over repeats.

    .venv/bin/python bench/sweep.py [--repeats 3] [--episodes 2000]

overhead/task = (wall x task slots (1 locally: each Monte Carlo uses every core) - sum of the cells' solve and Monte Carlo time) / cells: what
Dask (or the local loop) adds per cell beyond the work itself.
"""

import argparse
import os
import statistics
import time

import sasc
from sasc.sweep import read_config


def run(config, episodes, repeats, client=None, threads=None):
    walls, work = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        ds = sasc.sweep(config["problem"], config["grid"], config["policies"], episodes=episodes,
                        rng=config.get("rng", 0), client=client, threads=threads, progress=False)
        walls.append(time.perf_counter() - t)
        work.append(float(ds.solve_s.sum() + ds.mc_s.sum()))
    return ds, walls, work


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--config", default=os.path.join(os.path.dirname(__file__), "..", "examples", "sweep.toml"))
    args = parser.parse_args()
    config = read_config(args.config)
    from distributed import Client, LocalCluster

    cases = [("local, all cores per cell", None, None, 1),  # work_s is already the wall time of each parallel MC
             ("local, 1 thread per cell", None, 1, 1)]
    run(config, args.episodes, 1)  # warm up
    rows = []
    for name, _, threads, slots in cases:
        ds, walls, work = run(config, args.episodes, args.repeats, threads=threads)
        rows.append((name, ds, walls, work, slots))
    for workers in (1, 2):
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=50) as cluster, Client(cluster) as client:
            run(config, args.episodes, 1, client=client)  # warm up the workers
            ds, walls, work = run(config, args.episodes, args.repeats, client=client)
            rows.append((f"LocalCluster, {workers} worker process(es) x 1 thread", ds, walls, work, workers))
    for name, ds, walls, work, slots in rows:
        cells = ds.sizes["policy"] * (ds.expected_cost.size // ds.sizes["policy"])
        wall = statistics.median(walls)
        w = statistics.median(work)
        print(f"{name}: cells {cells} episodes {args.episodes} wall_s median {wall:.3f} min {min(walls):.3f} "
              f"max {max(walls):.3f} cells_per_s {cells / wall:.1f} work_s {w:.3f} "
              f"work_per_cell_ms {1e3 * w / cells:.2f} overhead_per_task_ms {1e3 * (wall * slots - w) / cells:.2f}")


if __name__ == "__main__":
    main()
