"""1-NN classification of the bundled UCR/UEA sets: the warped distance beside GDTW, DTW and Euclidean.

    python -m studies.compare_ucr --out DIR [--datasets GunPoint OSULeaf ...] [--test-subset N]
                                  [--loo-queries N] [--R-v 0.01 0.1 1] [--workers N]
                                  [--scheduler ADDRESS] [--quick]

Every test series of every dataset (:mod:`workbench.compare.datasets`: ArrowHead, BasicMotions,
GunPoint, ItalyPowerDemand, JapaneseVowels, OSULeaf, from the sktime wheel, offline) is labelled by
its nearest training series under each distance (:mod:`workbench.compare.nearest_neighbour`):

* ``euclidean``: the archive's ED; ``dtw``: full-window DTW (sum of squared differences along the
  path, the archive's DTW); ``dtw_window``: DTW with the window learned by leave-one-out on the
  training set over 0..100 % of the length, as the archive learns it (:func:`learn_window`);
* ``gdtw``: Deriso & Boyd's GDTW warp, then the squared misfit in original units; its
  regularisation scale ``s`` in ``(lambda_cum, lambda_inst) = s (1, 0.1)`` (gdtw's defaults at
  ``s = 1``) chosen among ``--gdtw-lambda`` by leave-one-out on ``--loo-queries`` training series;
  GDTW's grid is capped at ``--gdtw-max-samples`` (the misfit is evaluated at every sample);
* ``warped``: the workbench's warped distance of (1)/(5) by the DP + projected-Newton solver
  (:func:`workbench.compare.warp_dp.dp_warped_distance`), ``D_w(reference = test, signal = train)``;
  ``R_v`` among ``--R-v`` and the affine output warp (36)-(37) on/off chosen by leave-one-out on
  ``--loo-queries`` training series (the affine warp is tried where the series have at most
  ``--affine-max-length`` samples: it costs ~20x more per pair).  Without the affine warp candidates
  are pruned exactly by :func:`warped_lower_bound` (rate bounds and the ``R_v`` energy confine the
  warp to a band).  Unconverged solves are used (their value is the cost at a feasible warp, an upper
  bound) and counted.

Leave-one-out ties go to the earlier setting in the list (smaller ``R_v``, no affine warp; smaller
window).  Variable-length series (JapaneseVowels, 7-29 samples) are linearly resampled on ``[0, 1]``
to the longest length (29) before any method sees them.  Tasks (chunks of queries) run on Dask
(a LocalCluster of ``--workers`` processes, or ``--scheduler ADDRESS``), with a progress bar.

Data: the UCR Time Series Classification Archive and the UEA multivariate archive
(:data:`workbench.compare.datasets.ACKNOWLEDGEMENT`, repeated in ``summary.json``).
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.compare.datasets import ACKNOWLEDGEMENT, DATASETS, Dataset, load_dataset
from workbench.compare.nearest_neighbour import (
    DTW,
    GDTW,
    Euclidean,
    NeighbourResult,
    Warped,
    learn_window,
    merge_results,
    one_nearest_neighbour,
    resample,
)
from workbench.compare.warp_dp import dp_warped_distance
from workbench.errors import InputError
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json

__all__ = ["UCRConfig", "PUBLISHED", "prepared", "run", "report", "main", "METHODS"]

METHODS = ("warped", "gdtw", "dtw", "dtw_window", "euclidean")

#: Published 1-NN test accuracies.  UCR sets: the UCR 2018 archive's table (DataSummary: 1 - error of ED,
#: of DTW with the learned window (its percent), of full-window DTW).  UEA sets: Bagnall et al. 2018's
#: benchmark table (ED, dependent DTW ``DTW_D``, independent ``DTW_I``; their JapaneseVowels was padded to
#: equal length).  ED and full-window DTW of GunPoint, ArrowHead, ItalyPowerDemand and OSULeaf are
#: reproduced exactly by this study; the others are quoted, not re-derived.
PUBLISHED: dict[str, dict[str, float]] = {
    "ArrowHead": {"euclidean": 0.800, "dtw": 0.703, "dtw_window": 0.800, "window_percent": 0},
    "GunPoint": {"euclidean": 0.913, "dtw": 0.907, "dtw_window": 0.913, "window_percent": 0},
    "ItalyPowerDemand": {"euclidean": 0.955, "dtw": 0.950, "dtw_window": 0.955, "window_percent": 0},
    "OSULeaf": {"euclidean": 0.521, "dtw": 0.591, "dtw_window": 0.612, "window_percent": 7},
    "BasicMotions": {"euclidean": 0.676, "dtw": 0.975, "dtw_independent": 1.000},
    "JapaneseVowels": {"euclidean": 0.924, "dtw": 0.949, "dtw_independent": 0.959},
}


@dataclass
class UCRConfig:
    """Settings; the defaults are ``make compare_ucr``'s run (every test series of every bundled set)."""

    datasets: tuple[str, ...] = field(
        default=tuple(DATASETS), metadata=option("the datasets to classify", choices=tuple(DATASETS))
    )
    test_subset: int = field(default=0, metadata=option("the first N test series of each set (0: all)", minimum=0))
    train_subset: int = field(
        default=0, metadata=option("the first N training series of each set (0: all; smoke runs)", minimum=0)
    )
    loo_queries: int = field(
        default=20,
        metadata=option("training series classified by leave-one-out to choose warped/GDTW settings", minimum=1),
    )
    R_v: tuple[float, ...] = field(
        default=(0.01, 0.1, 1.0), metadata=option("warp-rate weights tried for the warped distance", minimum=0.0)
    )
    affine_max_length: int = field(
        default=0,
        metadata=option(
            "try the affine output warp on sets of at most this many samples (0: never; ~20-80x the cost per pair)",
            minimum=0,
        ),
    )
    gdtw_lambda: tuple[float, ...] = field(
        default=(0.1, 1.0, 10.0), metadata=option("GDTW regularisation scales s tried", above=0.0)
    )
    gdtw_max_samples: int = field(default=100, metadata=option("cap on GDTW's time grid", minimum=4))
    prune: bool = field(default=True, metadata=option("exact lower-bound pruning (LB_Keogh, the warp band)"))
    chunk: int = field(default=20, metadata=option("queries per Dask task", minimum=1))
    workers: int = field(default=2, metadata=option("LocalCluster worker processes (without --scheduler)", minimum=1))
    scheduler: str | None = field(
        default=None,
        metadata=option(
            "address of a running Dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster of --workers)"
        ),
    )

    @classmethod
    def quick(cls) -> UCRConfig:
        return cls(
            datasets=("ItalyPowerDemand", "GunPoint"),
            test_subset=4,
            loo_queries=3,
            R_v=(0.1,),
            gdtw_lambda=(1.0,),
            gdtw_max_samples=50,
            affine_max_length=0,
            workers=1,
        )

    def check(self) -> None:
        if len(set(self.datasets)) != len(self.datasets):
            raise InputError(f"--datasets names one twice: {list(self.datasets)}")


@functools.cache
def prepared(name: str, train_subset: int = 0) -> Dataset:
    """The dataset (its first ``train_subset`` training series, 0: all), variable-length series resampled to
    the longest length on [0, 1] (cached per process)."""
    dataset = load_dataset(name)
    if train_subset:
        dataset = dataset.subset(train=train_subset)
    if dataset.equal_length:
        return dataset
    length = dataset.lengths[1]
    return Dataset(
        dataset.name,
        tuple(resample(s, length) for s in dataset.train),
        dataset.train_labels,
        tuple(resample(s, length) for s in dataset.test),
        dataset.test_labels,
        dataset.archive,
        dataset.source + f" (resampled to {length} samples on [0, 1])",
    )


def _task(argument: tuple) -> NeighbourResult:
    """One Dask task: ``(dataset, metric, split, query indices, leave-one-out?, prune)`` -> 1-NN of the queries."""
    name, metric, split, indices, loo, prune, *rest = argument
    data = prepared(name, *rest)
    queries = [(data.train if split == "train" else data.test)[i] for i in indices]
    return one_nearest_neighbour(data.train, queries, metric, exclude=list(indices) if loo else None, prune=prune)


def _window_task(argument) -> tuple:
    name, train_subset = argument if isinstance(argument, tuple) else (argument, 0)
    data = prepared(name, train_subset)
    start = time.perf_counter()
    return (*learn_window(data.train, data.train_labels), time.perf_counter() - start)


def _loo_indices(n: int, count: int) -> list[int]:
    """``count`` training indices spread evenly over ``0..n-1`` (all when ``count >= n``)."""
    if count >= n:
        return list(range(n))
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, count)})


def _warped_candidates(config: UCRConfig, length: int) -> list[Warped]:
    affine = (False, True) if length <= config.affine_max_length else (False,)
    return [Warped(dp_warped_distance, R_v=float(r), affine=a) for a in affine for r in config.R_v]


def _gdtw_candidates(config: UCRConfig) -> list[GDTW]:
    return [
        GDTW(lambda_cum=float(s), lambda_inst=0.1 * float(s), max_samples=config.gdtw_max_samples)
        for s in config.gdtw_lambda
    ]


class _Progress:
    """tqdm on stderr over tasks."""

    def __init__(self, total: int, label: str):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=label, unit="task", file=sys.stderr, dynamic_ncols=True, mininterval=1.0)

    def step(self):
        self.bar.update(1)

    def close(self):
        self.bar.close()


def _run_all(client, jobs: list[tuple], function, label: str) -> list:
    """``function(job)`` for every job on the client, with a progress bar; results in job order."""
    from workbench.study.cluster import run_tasks

    results: list = [None] * len(jobs)
    failures: list[str] = []
    bar = _Progress(len(jobs), label)

    def store(index, record):
        bar.step()
        if record["status"] == "ok":
            results[index] = record["result"]
        else:
            failures.append(f"task {index}: {record['error']}")

    try:
        run_tasks(client, function, jobs, store)
    finally:
        bar.close()
    if failures:
        from workbench.errors import StudyError

        raise StudyError(f"{len(failures)} task(s) failed, first: {failures[0]}")
    return results


def _chunks(indices: Sequence[int], size: int) -> list[list[int]]:
    return [list(indices[i : i + size]) for i in range(0, len(indices), size)]


def run(config: UCRConfig, out, *, headline: str | None = None, study: str = "compare_ucr") -> dict:
    """Choose settings by leave-one-out, classify the test sets; ``summary.json`` and ``accuracy.png`` into
    ``out``.  ``headline``: a dataset whose accuracies, ``pairs`` and settings are repeated at the top level."""
    validate_config(config)
    check_output_folder(out)
    from workbench.study.cluster import connect

    start = time.perf_counter()
    data = {name: prepared(name, config.train_subset) for name in config.datasets}
    print(ACKNOWLEDGEMENT, flush=True)
    candidates = {
        name: {"warped": _warped_candidates(config, d.lengths[1]), "gdtw": _gdtw_candidates(config)}
        for name, d in data.items()
    }
    with connect(config.scheduler, config.workers) as client:
        # phase 1: leave-one-out on the training sets (DTW's window on all of them, the others on loo_queries)
        loo_jobs, loo_keys = [], []
        for name, d in data.items():
            queries = _loo_indices(len(d.train), config.loo_queries)
            for method, metrics in candidates[name].items():
                for k, metric in enumerate(metrics):
                    if len(metrics) == 1:
                        continue  # nothing to choose
                    for chunk in _chunks(queries, config.chunk):
                        loo_jobs.append((name, metric, "train", chunk, True, config.prune, config.train_subset))
                        loo_keys.append((name, method, k))
        window_results = _run_all(
            client, [(name, config.train_subset) for name in data], _window_task, "DTW window (LOO)"
        )
        loo_results = _run_all(client, loo_jobs, _task, "leave-one-out") if loo_jobs else []
        chosen: dict[str, dict] = {name: {} for name in data}
        loo_scores: dict[str, dict] = {name: {} for name in data}
        for name, d in data.items():
            for method, metrics in candidates[name].items():
                scores = []
                for k in range(len(metrics)):
                    parts = [r for key, r in zip(loo_keys, loo_results) if key == (name, method, k)]
                    if not parts:
                        scores.append(None)
                        continue
                    merged = merge_results(parts)
                    queries = _loo_indices(len(d.train), config.loo_queries)
                    scores.append(merged.accuracy(d.train_labels, d.train_labels[queries]))
                best = 0 if scores[0] is None else int(np.argmax(scores))  # first of the ties
                chosen[name][method] = metrics[best]
                loo_scores[name][method] = [
                    {"settings": m.settings(), "loo_accuracy": s} for m, s in zip(metrics, scores)
                ]
        # phase 2: the test sets
        test_jobs, test_keys = [], []
        for (name, d), window in zip(data.items(), window_results):
            r = window[1]
            metrics = {
                "euclidean": Euclidean(),
                "dtw": DTW(None),
                "dtw_window": DTW(r),
                "gdtw": chosen[name]["gdtw"],
                "warped": chosen[name]["warped"],
            }
            n_test = config.test_subset or len(d.test)
            for method, metric in metrics.items():
                for chunk in _chunks(list(range(min(n_test, len(d.test)))), config.chunk):
                    test_jobs.append((name, metric, "test", chunk, False, config.prune, config.train_subset))
                    test_keys.append((name, method))
        test_results = _run_all(client, test_jobs, _task, "test sets")
    summary: dict = {
        "config": asdict(config),
        "acknowledgement": ACKNOWLEDGEMENT,
        "variable_length": "resampled to the longest length on [0, 1] (linear) before every method",
        "datasets": {},
    }
    for (name, d), window in zip(data.items(), window_results):
        n_test = min(config.test_subset or len(d.test), len(d.test))
        entry: dict = {
            "train": len(d.train),
            "test": n_test,
            "length": d.lengths[1],
            "channels": d.channels,
            "published": PUBLISHED[name],
            "dtw_window_percent": window[0],
            "dtw_window_samples": window[1],
            "dtw_window_loo_accuracy": window[2][window[0]],
            "dtw_window_counts": window[3],
            "seconds_dtw_window_loo": window[4],
            "loo_queries": len(_loo_indices(len(d.train), config.loo_queries)),
            "loo": loo_scores[name],
        }
        for method in METHODS:
            parts = [r for key, r in zip(test_keys, test_results) if key == (name, method)]
            merged = merge_results(parts)
            entry[f"accuracy_{method}"] = merged.accuracy(d.train_labels, d.test_labels[:n_test])
            entry[f"evaluated_{method}"] = int(merged.evaluated.sum())
            entry[f"pruned_{method}"] = int(merged.pruned.sum())
            entry[f"unconverged_{method}"] = int(merged.unconverged.sum())
            entry[f"seconds_{method}"] = merged.seconds
        entry["chosen_warped"] = chosen[name]["warped"].settings()
        entry["chosen_gdtw"] = chosen[name]["gdtw"].settings()
        loo_seconds = sum(r.seconds for key, r in zip(loo_keys, loo_results) if key[0] == name)
        entry["seconds_loo"] = loo_seconds
        entry["seconds"] = loo_seconds + window[4] + sum(entry[f"seconds_{m}"] for m in METHODS)
        summary["datasets"][name] = entry
    summary["seconds"] = time.perf_counter() - start
    summary["seconds_note"] = (
        "per dataset: CPU seconds of its tasks summed over workers; top level: wall time of the whole run"
    )
    if headline is not None:
        entry = summary["datasets"][headline]
        summary.update({f"accuracy_{m}": entry[f"accuracy_{m}"] for m in METHODS})
        summary["pairs"] = entry["test"] * entry["train"]
    from workbench.plots.classification import plot_accuracies

    with study_output_dir(out, study) as folder:
        plot_accuracies(summary["datasets"], METHODS, folder / "accuracy.png")
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    rows = [
        f"{name}: " + ", ".join(f"{m} {entry[f'accuracy_{m}']:.3f}" for m in METHODS)
        for name, entry in summary["datasets"].items()
    ]
    return "compare_ucr 1-NN accuracy: " + "; ".join(rows) + f"; {summary['seconds']:.0f} s -> {out}"


def main(argv=None) -> int:
    return study_main("studies.compare_ucr", UCRConfig, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
