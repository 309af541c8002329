"""Sweep a study over every combination of parameters, each combination one Dask task.

``python -m studies.sweep SPEC.yaml --out DIR [--scheduler ADDRESS] [--workers N] [--debug]``

A spec (YAML)::

    study: compare            # a name in studies.registry (compare, ex24, puppet, probe)
    fixed: {knots: 30}        # parameters every task gets (optional)
    vary:                     # every combination of these lists is one task
      stretch: [1.2, 1.6]
      seed: [0, 1]
      reference+asf:          # names joined by '+' vary together: each value is a list of one per name
        - [clip.bvh, null]
        - [clip.amc, clip.asf]

Everything is checked before any task runs: the study name, every ``vary`` list non-empty,
and every task's parameters -- their names, and their types and ranges by the rules of
the study's config dataclass (``studies.registry``, :func:`workbench.study.cli.validate_config`),
so ``samples: "sixty"`` is one line naming the parameter and the spec, exit status 2,
not one raw error per task.  (``1e-3`` is read as a number, as YAML 1.2 does.)

``DIR`` is created with a ``manifest.json`` (``workbench.study.output``, study
``sweep``) before anything else is written into it; an existing ``DIR`` is used only
when it is empty or that manifest marks it as an earlier sweep's folder (to resume), so
``--out`` never writes into, nor deletes, a folder the sweep did not make.
``DIR/tasks/<id>.json`` holds one finished task (its parameters, status
``ok``/``failed``, result or error, seconds), written atomically (temporary file,
then ``os.replace``) by this process as the task's result arrives; ``<id>`` is a hash of
the task's parameters.  Re-running the same command skips every task whose file says
``ok`` (so an interrupted sweep resumes) and runs the failed and missing ones again.
At the end ``DIR/results.csv`` (one row per task, spec order) and ``DIR/results.png``
are written atomically too.  A task that raises is recorded failed with its error; a
worker that dies mid-task is retried by the scheduler, then recorded failed.  The exit
status is 0 when every task is ``ok``, 2 (one line: the counts) when one failed, or for a
refused spec or ``--out`` (``workbench.study.cli.study_main``'s error path; ``--debug``
for the traceback).
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from studies.registry import get_study
from workbench.errors import InputError, OutputFolderError, StudyError
from workbench.study.cli import Interrupted, option, study_main, validate_config
from workbench.study.cluster import connect, run_tasks
from workbench.study.output import check_output_folder, is_study_result, study_of, write_manifest

__all__ = [
    "SweepConfig",
    "SweepSpec",
    "load_spec",
    "expand",
    "varied_names",
    "task_id",
    "check_tasks",
    "check_sweep_folder",
    "open_sweep_folder",
    "run_sweep",
    "run",
    "report",
    "main",
]

#: the ``study`` of a sweep folder's manifest
SWEEP = "sweep"


@dataclass
class SweepConfig:
    """The sweep's command line: the spec, and where its tasks run."""

    spec: str = field(default="", metadata=option("the sweep spec (YAML)", positional=True))
    scheduler: str | None = field(
        default=None,
        metadata=option(
            "address of a running Dask scheduler, e.g. tcp://host:8786 (default: a LocalCluster of --workers)"
        ),
    )
    workers: int = field(default=2, metadata=option("LocalCluster worker processes (without --scheduler)", minimum=1))

    def check(self) -> None:
        if not self.spec.strip():
            raise InputError("SPEC is empty: name a sweep spec (YAML)")


def _yaml_loader():
    """PyYAML's safe loader, but reading ``1e-3`` as a number (YAML 1.2) instead of the string '1e-3'."""
    import yaml

    class SpecLoader(yaml.SafeLoader):
        pass

    SpecLoader.yaml_implicit_resolvers = {
        key: [r for r in resolvers if r[0] != "tag:yaml.org,2002:float"]
        for key, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    SpecLoader.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(
            r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+\.[0-9_]*
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$""",
            re.X,
        ),
        list("-+0123456789."),
    )
    return SpecLoader


@dataclass
class SweepSpec:
    """Fields: ``study`` name; ``fixed`` {name: value}; ``vary`` {name: [values]} (insertion order kept)."""

    study: str
    fixed: dict
    vary: dict
    source: str = "spec"


def load_spec(path) -> SweepSpec:
    """Read and check a YAML spec (study exists, parameters known, every ``vary`` entry a non-empty list)."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(f"sweep spec {path} does not exist")
    try:
        data = yaml.load(path.read_text(), Loader=_yaml_loader())
    except yaml.YAMLError as error:
        raise InputError(f"sweep spec {path}: not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise InputError(f"sweep spec {path}: expected a mapping with 'study', 'fixed', 'vary'")
    unknown = sorted(set(data) - {"study", "fixed", "vary"})
    if unknown:
        raise InputError(f"sweep spec {path}: unknown key(s) {unknown}; expected 'study', 'fixed', 'vary'")
    if "study" not in data:
        raise InputError(f"sweep spec {path}: missing 'study'")
    fixed, vary = data.get("fixed") or {}, data.get("vary") or {}
    for name, value in (("fixed", fixed), ("vary", vary)):
        if not isinstance(value, dict):
            raise InputError(f"sweep spec {path}: '{name}' must be a mapping")
    for name, values in vary.items():
        if not isinstance(values, list) or not values:
            raise InputError(f"sweep spec {path}: vary.{name} must be a non-empty list, got {values!r}")
        names = _names(name)
        if len(names) > 1 and any(not isinstance(v, list) or len(v) != len(names) for v in values):
            raise InputError(
                f"sweep spec {path}: every value of vary.{name} must be a list of {len(names)} "
                f"(one per name), got {values!r}"
            )
    both = sorted(set(fixed) & {n for key in vary for n in _names(key)})
    if both:
        raise InputError(f"sweep spec {path}: {both} both fixed and varied")
    spec = SweepSpec(study=str(data["study"]), fixed=dict(fixed), vary=dict(vary), source=str(path))
    check_tasks(spec)
    return spec


def check_tasks(spec: SweepSpec) -> list:
    """Every task's config (``studies.registry.Study.config``), or one :class:`InputError` naming the spec and
    the parameter (``fixed.X``/``vary.X``) of the first task refused."""
    study = get_study(spec.study)
    tasks = expand(spec)
    try:
        study.check(tasks[0])  # unknown names: one message for the whole spec
    except InputError as error:
        raise InputError(f"sweep spec {spec.source}: {error}") from None
    varied = {n: key for key in spec.vary for n in _names(key)}
    configs = []
    for number, params in enumerate(tasks, 1):
        try:
            configs.append(study.config(params))
        except InputError as error:
            message = str(error)
            name = study.failed_parameter(message, params)
            if name is not None and name not in varied:
                where = f"fixed.{message}"
            elif name is not None:
                where = f"vary.{varied[name]}: {message}" if varied[name] != name else f"vary.{message}"
            else:  # a rule across parameters: name the task
                where = (
                    f"task {number} of {len(tasks)} "
                    f"({', '.join(f'{n}={params[n]!r}' for n in varied) or 'fixed parameters'}): {message}"
                )
            raise InputError(f"sweep spec {spec.source}: {where}") from None
    return configs


def _names(key: str) -> list:
    return [part.strip() for part in str(key).split("+")]


def varied_names(spec: SweepSpec) -> list:
    """The varied parameter names, a ``a+b`` group split into its names."""
    return [n for key in spec.vary for n in _names(key)]


def expand(spec: SweepSpec) -> list:
    """Every combination of ``vary`` (first key slowest), merged over ``fixed``: a list of dicts."""
    keys = list(spec.vary)
    tasks = []
    for combo in itertools.product(*(spec.vary[k] for k in keys)):
        params = dict(spec.fixed)
        for key, value in zip(keys, combo):
            names = _names(key)
            params.update(zip(names, value) if len(names) > 1 else {names[0]: value})
        tasks.append(params)
    return tasks


def task_id(study: str, params: dict) -> str:
    """A stable id of one task: the study and its parameters, canonical JSON, hashed."""
    text = json.dumps({"study": study, "params": params}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _write_atomic(path: Path, text: str) -> None:
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def _read_task(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class _Progress:
    """tqdm if installed, else one plain ``done/total`` line per task."""

    def __init__(self, total: int, initial: int):
        self.total, self.done = total, initial
        try:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="task", file=sys.stderr, dynamic_ncols=True)
        except ImportError:
            self.bar = None
            print(f"sweep: {initial}/{total} tasks done", file=sys.stderr, flush=True)

    def step(self, failed: bool):
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
            if failed:
                self.bar.set_postfix_str("last task failed")
        else:
            print(
                f"sweep: {self.done}/{self.total} tasks done{' (last failed)' if failed else ''}",
                file=sys.stderr,
                flush=True,
            )

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _sweep_task(argument):
    """Runs on a worker: ``(study name, params) -> result dict``."""
    name, params = argument
    study = get_study(name)
    return study.run(study.config(params))


def check_sweep_folder(out, option: str = "--out") -> Path:
    """The absolute sweep folder ``out``: absent, empty, or an earlier sweep's (its manifest); else
    :class:`OutputFolderError` (one line, nothing touched)."""
    path = check_output_folder(out, option)
    if path.is_dir() and any(path.iterdir()):
        study = study_of(path)
        if study != SWEEP:
            raise OutputFolderError(
                f"{option} {os.fspath(out)!r} holds the results of the study {study!r}, "
                "not of a sweep: a sweep writes only into its own folder; name a new folder"
            )
    return path


def open_sweep_folder(out, spec: SweepSpec | None = None) -> Path:
    """:func:`check_sweep_folder`, then the folder made and marked by its manifest (before anything else)."""
    path = check_sweep_folder(out)
    path.mkdir(parents=True, exist_ok=True)
    if not is_study_result(path):
        write_manifest(path, SWEEP, spec=None if spec is None else spec.source)
    return path


def run_sweep(spec: SweepSpec, out, scheduler: str | None = None, workers: int = 2, client=None) -> dict:
    """Run the missing/failed tasks of ``spec`` into ``out``; returns counts and the rows.

    Every task is checked (:func:`check_tasks`) and ``out`` vetted (:func:`open_sweep_folder`) first.
    """
    check_tasks(spec)
    combos = expand(spec)
    ids = [task_id(spec.study, params) for params in combos]
    if len(set(ids)) != len(ids):
        raise InputError(f"sweep spec {spec.source}: some combinations repeat (a 'vary' list has duplicates)")
    out = open_sweep_folder(out, spec)
    tasks_dir = out / "tasks"
    tasks_dir.mkdir(exist_ok=True)
    done = {i for i, tid in enumerate(ids) if (_read_task(tasks_dir / f"{tid}.json") or {}).get("status") == "ok"}
    todo = [i for i in range(len(combos)) if i not in done]
    print(f"sweep {spec.study}: {len(combos)} tasks, {len(done)} already done, {len(todo)} to run", file=sys.stderr)
    counts = {"total": len(combos), "skipped": len(done), "ran": 0, "failed": 0}
    start = time.perf_counter()
    if todo:
        progress = _Progress(len(combos), len(done))

        def store(k, record):
            index = todo[k]
            row = {
                "id": ids[index],
                "study": spec.study,
                "params": combos[index],
                **record,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            }
            _write_atomic(tasks_dir / f"{ids[index]}.json", json.dumps(row, indent=1, default=str))
            counts["ran"] += 1
            counts["failed"] += record["status"] != "ok"
            progress.step(record["status"] != "ok")

        arguments = [(spec.study, combos[i]) for i in todo]
        keys = [f"sweep-{ids[i]}-{time.time_ns()}" for i in todo]
        try:
            if client is not None:
                run_tasks(client, _sweep_task, arguments, store, keys=keys)
            else:
                with connect(scheduler, workers=workers) as own:
                    run_tasks(own, _sweep_task, arguments, store, keys=keys)
        finally:
            progress.close()
    counts["seconds"] = time.perf_counter() - start
    rows = [
        _read_task(tasks_dir / f"{tid}.json") or {"id": tid, "params": params, "status": "missing"}
        for tid, params in zip(ids, combos)
    ]
    write_results(out, spec, rows)
    counts["rows"] = rows
    return counts


def write_results(out: Path, spec: SweepSpec, rows: list) -> None:
    """``results.csv``: id, status, the varied and fixed parameters, every result key (``result_`` prefixed
    where it repeats a parameter's or a column's name), seconds, error; and the figure."""
    params = varied_names(spec) + [k for k in spec.fixed if k not in varied_names(spec)]
    result_keys = []
    for row in rows:
        for key in row.get("result") or {}:
            if key not in result_keys:
                result_keys.append(key)
    reserved = set(params) | {"id", "status", "seconds", "error"}
    # A result named like a parameter (the puppet reports its 'reference') keeps both columns apart.
    result_columns = [f"result_{k}" if k in reserved else k for k in result_keys]
    header = ["id", "status"] + params + result_columns + ["seconds", "error"]
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(header)
    for row in rows:
        result = row.get("result") or {}
        writer.writerow(
            [row.get("id"), row.get("status")]
            + [row["params"].get(k) for k in params]
            + [result.get(k) for k in result_keys]
            + [row.get("seconds"), row.get("error", "")]
        )
    _write_atomic(out / "results.csv", buffer.getvalue())
    try:
        from workbench.plots.sweep import plot_sweep

        plot_sweep(out / "results.png", varied_names(spec), rows, result_keys)
    except Exception as error:  # noqa: BLE001 - the table is the result; a figure problem must not lose it
        print(f"sweep: figure not written: {error}", file=sys.stderr)


def run(config: SweepConfig, out) -> dict:
    """The sweep of ``config.spec`` into ``out``: the counts; :class:`StudyError` (exit 2) when a task failed."""
    validate_config(config)
    check_sweep_folder(out)
    spec = load_spec(config.spec)
    try:
        counts = run_sweep(spec, out, scheduler=config.scheduler, workers=config.workers)
    except Interrupted:
        tasks = Path(out) / "tasks"
        kept = len(list(tasks.glob("*.json"))) if tasks.is_dir() else 0
        print(f"sweep: {kept} finished task(s) kept in {tasks}; the same command resumes", file=sys.stderr, flush=True)
        raise
    summary = {"study": spec.study, "spec": spec.source, **{k: v for k, v in counts.items() if k != "rows"}}
    if counts["failed"]:
        raise StudyError(
            f"{counts['failed']} of {counts['total']} tasks failed ({_counts(summary)}); "
            f"see {Path(out) / 'results.csv'}"
        )
    return summary


def _counts(summary: dict) -> str:
    return (
        f"{summary['study']}: {summary['total']} tasks, {summary['skipped']} skipped (done before), "
        f"{summary['ran']} ran ({summary['failed']} failed) in {summary['seconds']:.1f} s"
    )


def report(summary: dict, out) -> str:
    return f"sweep {_counts(summary)} -> {Path(out) / 'results.csv'}"


def main(argv=None) -> int:
    return study_main(
        "studies.sweep",
        SweepConfig,
        run,
        argv,
        report=report,
        description=__doc__,
        out_help="the sweep's folder (tasks/, results.csv): created, or resumed if an earlier sweep "
        "made it (its manifest.json); anything else is refused",
        interrupted="the finished tasks are kept and the same command resumes",
    )


if __name__ == "__main__":
    sys.exit(main())
