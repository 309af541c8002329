"""The same sweep (study ``compare``: stretches x noise seeds) on a LocalCluster of 1 and of 2 workers.

``python -m benchmarks.sweep --out DIR [--quick]`` (``make bench-sweep``) prints the wall time of
each (cluster start-up excluded, every task run afresh in a new folder) and their ratio, and
writes them to ``DIR/summary.json``.  The default is 16 tasks (4 stretches x 4 seeds);
``--quick`` runs 4 (2 x 2), enough to show the machinery works, too few to measure scaling.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from studies.sweep import SweepSpec, run_sweep
from workbench.study.cli import option, study_main, validate_config
from workbench.study.cluster import connect
from workbench.study.output import check_output_folder, study_output_dir, write_json


@dataclass
class SweepBenchConfig:
    """The sweep timed: ``stretches`` x ``seeds`` tasks of study ``compare`` at ``samples`` samples, ``knots`` knots."""

    stretches: tuple[float, ...] = field(
        default=(1.1, 1.3, 1.5, 1.7), metadata=option("time stretches of the copies compared", above=0.0)
    )
    seeds: tuple[int, ...] = field(default=(0, 1, 2, 3), metadata=option("noise seeds", minimum=0))
    samples: int = field(default=60, metadata=option("samples per signal", minimum=4))
    knots: int = field(default=30, metadata=option("knots of each warped comparison", minimum=3))

    @classmethod
    def quick(cls) -> SweepBenchConfig:
        return cls(stretches=(1.1, 1.5), seeds=(0, 1))

    def spec(self) -> SweepSpec:
        return SweepSpec(
            study="compare",
            fixed={"samples": self.samples, "knots": self.knots},
            vary={"stretch": list(self.stretches), "seed": list(self.seeds)},
            source="benchmarks/sweep.py",
        )


def measure(spec: SweepSpec, workers: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as folder, connect(workers=workers) as client:
        client.run(lambda: None)  # workers up and importing before the clock starts
        start = time.perf_counter()
        counts = run_sweep(spec, Path(folder) / "out", client=client)
        wall = time.perf_counter() - start
    task_seconds = sum(r.get("seconds") or 0.0 for r in counts["rows"])
    return {
        "workers": workers,
        "wall_seconds": wall,
        "tasks": counts["ran"],
        "failed": counts["failed"],
        "sum_task_seconds": task_seconds,
    }


def run(config: SweepBenchConfig, out) -> dict:
    """One then two workers on the same tasks; ``out/summary.json``."""
    validate_config(config)
    check_output_folder(out)
    spec = config.spec()
    one, two = measure(spec, 1), measure(spec, 2)
    ratio = one["wall_seconds"] / two["wall_seconds"]
    for m in (one, two):
        print(
            f"{m['workers']} worker(s): {m['tasks']} tasks ({m['failed']} failed) in {m['wall_seconds']:.1f} s wall, "
            f"{m['sum_task_seconds']:.1f} s summed over tasks"
        )
    print(f"speed-up 1 -> 2 workers: {ratio:.2f}x")
    summary = {"one_worker": one, "two_workers": two, "speedup": ratio, "settings": asdict(config)}
    with study_output_dir(out, "bench-sweep") as folder:
        write_json(folder / "summary.json", summary)
    return summary


def main(argv=None) -> int:
    return study_main(
        "benchmarks.sweep",
        SweepBenchConfig,
        run,
        argv,
        description=__doc__,
        report=lambda summary, out: f"bench-sweep: -> {out}/summary.json",
    )


if __name__ == "__main__":
    sys.exit(main())
