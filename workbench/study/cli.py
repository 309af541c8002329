"""One contract for every study and benchmark: a ``Config`` dataclass, ``run(config, out) -> summary``, one ``main``.

After Drake's ``examples/hardware_sim/hardware_sim.py``: a study is a dataclass of
every knob plus a thin ``main``.  Each field carries its help text, unit and the
range it must lie in through :func:`option`; from those :func:`build_parser` makes
the command line (``--field-name``, the same names across studies, each listed in
``--help`` with its default and, where different, its ``--quick`` value), and
:func:`validate_config` checks a config built in Python just the same (type, finite,
range, choices, then the class's own ``check()`` for rules across fields).  A value
is never silently replaced.

:func:`study_main` is the one error path:

* a bad option or a :class:`~workbench.errors.WorkbenchError` prints one line
  ``NAME: error: ...`` to stderr and returns 2; any other exception prints one line
  and returns 1; ``--debug`` (or ``WORKBENCH_DEBUG=1``) re-raises for the traceback;
* ``--out`` is vetted (:func:`~workbench.study.output.check_output_folder`) before
  any computing starts;
* SIGINT and SIGTERM raise :class:`Interrupted` in the main thread, so every
  ``with`` block unwinds (the temporary results folder is removed, worker processes
  are stopped by :func:`workbench.study.workers.process_pool`), and the study ends
  with one line and exit status ``128 + signal``.

>>> from dataclasses import dataclass, field
>>> @dataclass
... class Demo:
...     knots: int = field(default=11, metadata=option("number of knots", minimum=2))
...     R_v: float = field(default=0.1, metadata=option("warp-rate weight", above=0.0))
>>> validate_config(Demo(knots=1))
Traceback (most recent call last):
...
workbench.errors.InputError: --knots must be >= 2 (got 1)
>>> validate_config(Demo(R_v=float("nan")))
Traceback (most recent call last):
...
workbench.errors.InputError: --R-v must be a finite number (got nan)
>>> config_from_args(Demo, build_parser(Demo, "demo").parse_args(["--out", "x", "--knots", "5"]))
Demo(knots=5, R_v=0.1)
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import re
import signal
import sys
import types
import typing
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import InputError, WorkbenchError
from workbench.study.output import check_output_folder, is_study_result

__all__ = [
    "option",
    "validate_config",
    "build_parser",
    "config_from_args",
    "study_main",
    "Interrupted",
    "terminate_on_signals",
    "config_options",
    "OptionSpec",
]

_KEY = "workbench"


def option(
    help: str,
    *,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    above: float | None = None,
    below: float | None = None,
    choices: Sequence[Any] | None = None,
    flag: str | None = None,
    aliases: Sequence[str] = (),
    positional: bool = False,
    command_line: bool = True,
) -> dict:
    """Field metadata for a study config: ``field(default=..., metadata=option("...", minimum=1))``.

    ``minimum``/``maximum`` are inclusive bounds, ``above``/``below`` exclusive ones;
    ``flag`` overrides the option's name (default ``--`` + the field name with ``-`` for
    ``_``), ``aliases`` adds older spellings; ``command_line=False`` keeps a field out of
    the command line (it is still validated).
    """
    return {
        _KEY: dict(
            help=help,
            unit=unit,
            minimum=minimum,
            maximum=maximum,
            above=above,
            below=below,
            choices=None if choices is None else tuple(choices),
            flag=flag,
            aliases=tuple(aliases),
            positional=positional,
            command_line=command_line,
        )
    }


@dataclasses.dataclass(frozen=True)
class OptionSpec:
    """One leaf field of a (possibly nested) config: where it lives, its type and its rules."""

    path: tuple[str, ...]  # attribute names from the config down to the field
    name: str
    kind: type  # int, float, str, bool or tuple (of ``item``)
    item: type | None
    optional: bool
    rules: dict

    @property
    def element(self) -> type:
        """The type of one value: ``item`` for a tuple option, ``kind`` otherwise."""
        return self.item if self.item is not None else self.kind

    @property
    def flag(self) -> str:
        return self.rules.get("flag") or "--" + self.name.replace("_", "-")

    @property
    def dest(self) -> str:
        return "__".join(self.path)


def _unwrap(annotation: Any) -> tuple[Any, bool]:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(annotation)) == 2:
            return args[0], True
    return annotation, False


def config_options(config_type: type, prefix: tuple[str, ...] = ()) -> list[OptionSpec]:
    """Every leaf option of ``config_type``, nested dataclasses flattened (their fields keep their own names)."""
    hints = typing.get_type_hints(config_type)
    specs: list[OptionSpec] = []
    for f in dataclasses.fields(config_type):
        annotation, optional = _unwrap(hints[f.name])
        if dataclasses.is_dataclass(annotation):
            specs += config_options(typing.cast(type, annotation), prefix + (f.name,))
            continue
        rules = dict(f.metadata.get(_KEY) or option("", command_line=False)[_KEY])
        item = None
        if typing.get_origin(annotation) is tuple:
            item = typing.get_args(annotation)[0]
            annotation = tuple
        if annotation not in (int, float, str, bool, tuple):
            raise TypeError(f"{config_type.__name__}.{f.name}: unsupported option type {annotation!r}")
        specs.append(OptionSpec(prefix + (f.name,), f.name, annotation, item, optional, rules))
    return specs


def _get(config: Any, path: tuple[str, ...]) -> Any:
    for name in path:
        config = getattr(config, name)
    return config


def _bad(spec: OptionSpec, what: str, value: Any) -> InputError:
    return InputError(f"{spec.flag} must be {what} (got {value!r})")


def _check_scalar(spec: OptionSpec, kind: type, value: Any) -> None:
    unit = f" {spec.rules['unit']}" if spec.rules.get("unit") else ""
    if kind is bool:
        if not isinstance(value, bool):
            raise _bad(spec, "true or false", value)
        return
    if kind is str:
        if not isinstance(value, str):
            raise _bad(spec, "a string", value)
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _bad(spec, "an integer", value)
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _bad(spec, "a number", value)
        if not math.isfinite(value):
            raise _bad(spec, "a finite number", value)
    choices = spec.rules.get("choices")
    if choices is not None and value not in choices:
        raise _bad(spec, "one of " + ", ".join(map(str, choices)), value)
    for key, op, test in (
        ("minimum", ">=", lambda v, b: v >= b),
        ("maximum", "<=", lambda v, b: v <= b),
        ("above", ">", lambda v, b: v > b),
        ("below", "<", lambda v, b: v < b),
    ):
        bound = spec.rules.get(key)
        if bound is not None and not test(value, bound):
            raise _bad(spec, f"{op} {bound:g}{unit}", value)


def validate_config(config: Any) -> Any:
    """Check every field of ``config`` against its :func:`option` rules, then ``config.check()``; return it."""
    for spec in config_options(type(config)):
        value = _get(config, spec.path)
        if value is None:
            if not spec.optional:
                raise _bad(spec, "given", value)
            continue
        if spec.kind is tuple:
            if not isinstance(value, (tuple, list)) or not value:
                raise _bad(spec, f"a non-empty list of {spec.element.__name__}", value)
            for element in value:
                _check_scalar(spec, spec.element, element)
        else:
            _check_scalar(spec, spec.kind, value)
    check = getattr(config, "check", None)
    if callable(check):
        check()
    return config


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


class StudyArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (``PROG: error: ...; see --help``) and exit status 2.

    Negative numbers in any notation (``--tolerance -1e-9``) are read as values, not options, so that the
    range check can name them.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
        )

    def error(self, message: str) -> typing.NoReturn:
        label = _label(self.prog.rsplit(" ", 1)[-1])
        self.exit(2, f"{label}: error: {message} (see --help)\n")


def _shown(value: Any) -> str:
    if isinstance(value, tuple):
        return " ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


OUT_HELP = (
    "results folder: created, or replaced only if an earlier study wrote it (its manifest.json); "
    "anything else is refused"
)


def build_parser(
    config_type: type, prog: str, description: str = "", *, out_required: bool = True, out_help: str = OUT_HELP
) -> argparse.ArgumentParser:
    """The command line of a study: ``--out``, ``--quick`` (when the config has ``quick()``), ``--debug``, every field."""
    parser = StudyArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    default = config_type()
    quick = config_type.quick() if hasattr(config_type, "quick") else None
    positionals = [s for s in config_options(config_type) if s.rules.get("positional")]
    for spec in positionals:
        parser.add_argument(spec.dest, metavar=spec.name.upper(), help=spec.rules["help"])
    parser.add_argument(
        "--out",
        required=out_required,
        default=None,
        metavar="DIR",
        help=out_help + ("" if out_required else " (optional)"),
    )
    if quick is not None:
        parser.add_argument("--quick", action="store_true", help="the reduced settings of the tests (see each option)")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback of an error (also: WORKBENCH_DEBUG=1)"
    )
    group = parser.add_argument_group("settings")
    for spec in config_options(config_type):
        if not spec.rules["command_line"] or spec.rules.get("positional"):
            continue
        text = spec.rules["help"]
        if spec.rules.get("unit"):
            text += f" [{spec.rules['unit']}]"
        ranges = [
            f"{op} {spec.rules[key]:g}"
            for key, op in (("minimum", ">="), ("above", ">"), ("maximum", "<="), ("below", "<"))
            if spec.rules.get(key) is not None
        ]
        notes = [", ".join(ranges)] if ranges else []
        if _get(default, spec.path) is not None:
            notes.append(f"default: {_shown(_get(default, spec.path))}")
        if quick is not None and _get(quick, spec.path) != _get(default, spec.path):
            notes.append(f"quick: {_shown(_get(quick, spec.path))}")
        if notes:
            text += " (" + "; ".join(notes) + ")"
        names = [spec.flag, *spec.rules.get("aliases", ())]
        if "_" in spec.name and spec.name.lower() != spec.name and spec.rules.get("flag") is None:
            names.append("--" + spec.name)  # a maths name keeps its spelling too (--R_v)
        kwargs: dict = dict(dest=spec.dest, default=None, help=text.replace("%", "%%"))
        if spec.kind is bool:
            kwargs["action"] = argparse.BooleanOptionalAction
        else:
            kind = spec.element
            kwargs["type"] = {float: _finite_float, int: _integer, str: str}[kind]
            kwargs["metavar"] = spec.name.upper() if kind is str else kind.__name__.upper()
            if spec.kind is tuple:
                kwargs["nargs"] = "+"
            if spec.rules.get("choices") is not None:
                kwargs["choices"] = spec.rules["choices"]
                kwargs.pop("metavar")
        group.add_argument(*names, **kwargs)
    return parser


def config_from_args(config_type: type, args: argparse.Namespace) -> Any:
    """``config_type()`` (or its ``quick()`` with ``--quick``) with every option given on the command line applied."""
    config = config_type.quick() if getattr(args, "quick", False) else config_type()  # type: ignore[attr-defined]
    for spec in config_options(config_type):
        value = getattr(args, spec.dest, None)
        if value is None:
            continue
        if spec.kind is tuple:
            value = tuple(value)
        target = _get(config, spec.path[:-1])
        try:
            setattr(target, spec.path[-1], value)
        except dataclasses.FrozenInstanceError:
            config = _replace_path(config, spec.path, value)
    return config


def _replace_path(config: Any, path: tuple[str, ...], value: Any) -> Any:
    if len(path) == 1:
        return dataclasses.replace(config, **{path[0]: value})
    return dataclasses.replace(config, **{path[0]: _replace_path(getattr(config, path[0]), path[1:], value)})


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; a ``KeyboardInterrupt`` so that ``except Exception`` never swallows it."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


@contextlib.contextmanager
def terminate_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (then restored)."""

    def handler(signum, frame):
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _label(module: str) -> str:
    """What a message starts with: ``puppet`` for ``studies.puppet``, ``bench-core`` for ``benchmarks.core``."""
    package, _, name = module.rpartition(".")
    return f"bench-{name}" if package == "benchmarks" else name


def _debug(args: argparse.Namespace) -> bool:
    return bool(getattr(args, "debug", False)) or os.environ.get("WORKBENCH_DEBUG", "").strip() not in ("", "0")


def study_main(
    name: str,
    config_type: type,
    run: Callable[[Any, Any], dict],
    argv: Sequence[str] | None = None,
    *,
    report: Callable[[dict, Any], str] | None = None,
    description: str = "",
    out_required: bool = True,
    out_help: str = OUT_HELP,
    interrupted: str = "nothing written",
) -> int:
    """Parse, validate, vet ``--out``, run under the signal handlers, print ``report(summary, out)``; the exit status.

    ``out_help`` and ``interrupted`` (what an interruption leaves) are for a study that writes its
    folder bit by bit, such as a resumable sweep.
    """
    parser = build_parser(config_type, f"python -m {name}", description, out_required=out_required, out_help=out_help)
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, or a malformed option (already printed as one line)
        return int(done.code or 0)
    label = _label(name)
    out: Path | None = None
    try:
        with terminate_on_signals():
            config = validate_config(config_from_args(config_type, args))
            out = None if args.out is None else check_output_folder(args.out)
            summary = run(config, out)
    except Interrupted as interruption:
        kept = f"; the earlier results in {args.out} are untouched" if out is not None and is_study_result(out) else ""
        print(
            f"{label}: interrupted by {signal.Signals(interruption.signum).name}: {interrupted}{kept}", file=sys.stderr
        )
        return 128 + interruption.signum
    except WorkbenchError as error:
        if _debug(args):
            raise
        print(f"{label}: error: {error}", file=sys.stderr)
        return 2
    except Exception as error:  # noqa: BLE001 - one line for the user, the traceback with --debug
        if _debug(args):
            raise
        print(
            f"{label}: internal error: {type(error).__name__}: {error} (rerun with --debug for the traceback)",
            file=sys.stderr,
        )
        return 1
    if report is not None:
        print(report(summary, out), flush=True)
    return 0
