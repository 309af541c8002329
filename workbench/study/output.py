"""Writing a study's outputs: all or nothing, and only into a folder the workbench owns.

A study writes into a fresh temporary folder beside its final folder and renames
it into place only when everything has been written, so an interrupted or failed
run never leaves a half-written ``DIR`` (and never clobbers an earlier one until
the new one is complete).

A results folder is marked by a ``manifest.json`` that names the writer
(:data:`WRITER`), the study and the time.  ``DIR`` is replaced only when it is
absent, an empty folder, or a folder so marked; everything else (the working
directory or one of its ancestors, a git work tree, a file, a folder holding
anything else) is refused by :func:`check_output_folder` with a one-line
:class:`~workbench.errors.OutputFolderError`, before anything is touched.  Studies
call it before any computing starts, so an impossible ``--out`` is found in a
second, not after the solves.
"""

from __future__ import annotations

import datetime
import json
import math
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import OutputFolderError

__all__ = [
    "study_output_dir",
    "write_json",
    "to_jsonable",
    "check_output_folder",
    "is_study_result",
    "study_of",
    "write_manifest",
    "MANIFEST",
    "WRITER",
]

MANIFEST = "manifest.json"
WRITER = "warping-workbench"


def to_jsonable(value: Any) -> Any:
    """Convert numpy scalars/arrays and dataclass-like values into JSON-ready types.

    Non-finite floats become ``None`` (JSON has no NaN), so a reader never has to
    guess whether ``NaN`` was a number.
    """
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            json.dump(to_jsonable(data), handle, indent=2, sort_keys=False)
            handle.write("\n")
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; a summary is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def study_of(folder: str | os.PathLike) -> str | None:
    """The study named by ``folder``'s ``manifest.json`` if the workbench wrote it, else None."""
    try:
        manifest = json.loads((Path(folder) / MANIFEST).read_text())
        return str(manifest.get("study")) if manifest.get("written_by") == WRITER else None
    except (OSError, ValueError, AttributeError):
        return None


def is_study_result(folder: str | os.PathLike) -> bool:
    """True when ``folder`` holds a ``manifest.json`` written by the workbench (an earlier study's results)."""
    return study_of(folder) is not None


def _nearest_existing(path: Path) -> Path:
    while not path.exists():
        path = path.parent
    return path


def check_output_folder(out: str | os.PathLike | None, option: str = "--out") -> Path:
    """The absolute results folder for ``out``, or :class:`OutputFolderError` (one line, nothing touched).

    Refused: an empty name, the working directory or one of its ancestors, a git work
    tree, an existing file, an existing non-empty folder that is not an earlier study's
    results (see :func:`is_study_result`), and a place where no folder can be made (the
    nearest existing ancestor is a file, or a temporary folder cannot be created in it).

    >>> import os, tempfile
    >>> check_output_folder(".")
    Traceback (most recent call last):
    ...
    workbench.errors.OutputFolderError: --out '.' is the working directory or one of its ancestors: name a new folder, e.g. results/NAME
    """
    text = "" if out is None else os.fspath(out)
    if not text.strip():
        raise OutputFolderError(f"{option} is empty: name a new folder, e.g. results/NAME")
    path = Path(text).expanduser().resolve()
    cwd = Path.cwd().resolve()
    if cwd == path or path in cwd.parents:
        raise OutputFolderError(
            f"{option} {text!r} is the working directory or one of its ancestors: name a new folder, e.g. results/NAME"
        )
    if path.exists():
        if not path.is_dir():
            raise OutputFolderError(f"{option} {text!r} is an existing file, not a results folder: name a new folder")
        if (path / ".git").exists():
            raise OutputFolderError(f"{option} {text!r} is a git work tree: name a new folder, e.g. results/NAME")
        if any(path.iterdir()) and not is_study_result(path):
            raise OutputFolderError(
                f"{option} {text!r} is a folder with other files in it (no {MANIFEST} "
                "of an earlier study): it is not replaced; name a new or empty folder"
            )
    anchor = _nearest_existing(path.parent)
    if not anchor.is_dir():
        raise OutputFolderError(f"{option} {text!r} cannot be made: {anchor} is a file")
    try:  # root passes os.access everywhere, so try for real (e.g. /proc refuses new folders)
        Path(tempfile.mkdtemp(prefix=".workbench-probe.", dir=anchor)).rmdir()
    except OSError as error:
        raise OutputFolderError(
            f"{option} {text!r} cannot be made: {anchor} is not writable ({error.strerror or error})"
        ) from None
    return path


def write_manifest(folder: str | os.PathLike, study: str, **extra: Any) -> Path:
    """Mark ``folder`` as the results of ``study`` (:data:`MANIFEST`: writer, study, time, command, ``extra``).

    :func:`study_output_dir` calls it; a study that fills its folder bit by bit (a resumable sweep)
    calls it itself when it makes the folder.
    """
    return write_json(
        Path(folder) / MANIFEST,
        {
            "written_by": WRITER,
            "study": study,
            "written_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "command": [os.path.basename(sys.executable), *sys.argv],
            **extra,
        },
    )


@contextmanager
def study_output_dir(out: str | os.PathLike, study: str) -> Iterator[Path]:
    """Yield a temporary folder; on success it replaces ``out`` (marked by a manifest), on failure it is removed.

    ``out`` is vetted by :func:`check_output_folder` before the folder is made and
    again just before the rename (a user may have put a file there meanwhile); an
    interruption (``KeyboardInterrupt``, including the studies' SIGTERM) removes the
    temporary folder too.

    >>> import tempfile, pathlib
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with study_output_dir(root / "run", "demo") as tmp:
    ...     _ = (tmp / "a.txt").write_text("x")
    >>> sorted(p.name for p in (root / "run").iterdir())
    ['a.txt', 'manifest.json']
    >>> (root / "mine").mkdir(); _ = (root / "mine" / "notes.txt").write_text("keep")
    >>> with study_output_dir(root / "mine", "demo") as tmp:
    ...     pass
    Traceback (most recent call last):
    ...
    workbench.errors.OutputFolderError: --out '...' is a folder with other files in it (no manifest.json of an earlier study): it is not replaced; name a new or empty folder
    >>> (root / "mine" / "notes.txt").read_text()
    'keep'
    """
    out = check_output_folder(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial.", dir=out.parent))
    os.chmod(tmp, 0o755)  # mkdtemp creates 0700; the renamed results folder is for everyone to read
    try:
        yield tmp
        write_manifest(tmp, study)
        check_output_folder(out)
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=out.parent))
            os.replace(out, old / out.name)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
