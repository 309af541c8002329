"""The same 16-task sweep (study ``compare``: 4 stretches x 4 noise seeds) on a LocalCluster of 1 and of 2 workers.

``python -m benchmarks.sweep [--out FILE.json]`` (``make bench-sweep``) prints the wall time
of each (cluster start-up excluded, every task run afresh in a new folder) and their ratio.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from studies.sweep import SweepSpec, run_sweep
from workbench.cluster import connect
from workbench.study_output import write_json

SPEC = SweepSpec(study="compare", fixed={"samples": 60, "num_knots": 30},
                 vary={"stretch": [1.1, 1.3, 1.5, 1.7], "seed": [0, 1, 2, 3]}, source="benchmarks/sweep.py")


def measure(workers: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as folder, connect(workers=workers) as client:
        client.run(lambda: None)  # workers up and importing before the clock starts
        start = time.perf_counter()
        counts = run_sweep(SPEC, Path(folder) / "out", client=client)
        wall = time.perf_counter() - start
    task_seconds = sum(r.get("seconds") or 0.0 for r in counts["rows"])
    return {"workers": workers, "wall_seconds": wall, "tasks": counts["ran"], "failed": counts["failed"],
            "sum_task_seconds": task_seconds}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="write the numbers as JSON here")
    args = parser.parse_args(argv)
    one, two = measure(1), measure(2)
    ratio = one["wall_seconds"] / two["wall_seconds"]
    for m in (one, two):
        print(f"{m['workers']} worker(s): {m['tasks']} tasks ({m['failed']} failed) in {m['wall_seconds']:.1f} s wall, "
              f"{m['sum_task_seconds']:.1f} s summed over tasks")
    print(f"speed-up 1 -> 2 workers: {ratio:.2f}x")
    if args.out:
        write_json(Path(args.out), {"one_worker": one, "two_workers": two, "speedup": ratio})
    return 0


if __name__ == "__main__":
    sys.exit(main())
