"""The study contract: options from the config's fields, every value checked, one line per failure."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from workbench.errors import InputError, StudyError
from workbench.study.cli import build_parser, config_from_args, option, study_main, validate_config


@dataclass
class Weights:
    Q: float = field(default=1.0, metadata=option("tracking weight", above=0.0))


@dataclass
class Demo:
    knots: int = field(default=11, metadata=option("number of knots", minimum=2))
    time_limit: float = field(default=10.0, metadata=option("wall time", unit="s", above=0.0))
    solver: str = field(default="snopt", metadata=option("solver", choices=("snopt", "ipopt")))
    clip: str | None = field(default=None, metadata=option("a clip"))
    ns: tuple[int, ...] = field(default=(1, 2), metadata=option("sizes", minimum=1))
    plot: bool = field(default=True, metadata=option("draw figures"))
    weights: Weights = field(default_factory=Weights)

    @classmethod
    def quick(cls) -> Demo:
        return cls(knots=5)

    def check(self) -> None:
        if self.solver == "ipopt" and self.knots > 100:
            raise InputError("--solver ipopt needs --knots <= 100")


def parse(*argv):
    return config_from_args(Demo, build_parser(Demo, "python -m studies.demo").parse_args(["--out", "x", *argv]))


def test_options_come_from_the_fields_with_their_defaults_and_quick_values():
    text = build_parser(Demo, "python -m studies.demo").format_help()
    for flag in (
        "--knots",
        "--time-limit",
        "--solver",
        "--clip",
        "--ns",
        "--plot",
        "--no-plot",
        "--Q",
        "--quick",
        "--debug",
        "--out",
    ):
        assert flag in text, flag
    assert "(>= 2; default: 11; quick: 5)" in text and "[s] (> 0; default: 10)" in text


def test_values_given_replace_the_defaults_and_quick_and_nothing_else():
    assert parse() == Demo()
    assert parse("--quick").knots == 5
    config = parse("--quick", "--knots", "7", "--ns", "3", "4", "--no-plot", "--Q", "2.5")
    assert (config.knots, config.ns, config.plot, config.weights.Q, config.time_limit) == (7, (3, 4), False, 2.5, 10.0)


@pytest.mark.parametrize(
    "config, message",
    [
        (Demo(knots=1), "--knots must be >= 2 (got 1)"),
        (Demo(knots=0), "--knots must be >= 2 (got 0)"),  # 0 is refused, never replaced by a default
        (Demo(knots="abc"), "--knots must be an integer"),
        (Demo(knots=True), "--knots must be an integer"),
        (Demo(knots=3.0), "--knots must be an integer"),
        (Demo(time_limit=0.0), "--time-limit must be > 0 s (got 0.0)"),
        (Demo(time_limit=float("nan")), "--time-limit must be a finite number"),
        (Demo(solver="newton"), "--solver must be one of snopt, ipopt"),
        (Demo(ns=(1, 0)), "--ns must be >= 1 (got 0)"),
        (Demo(ns=()), "--ns must be a non-empty list"),
        (Demo(weights=Weights(Q=-1.0)), "--Q must be > 0"),
        (Demo(solver="ipopt", knots=200), "--solver ipopt needs --knots <= 100"),
    ],
)
def test_a_config_built_in_python_is_checked_like_the_command_line(config, message):
    with pytest.raises(InputError) as error:
        validate_config(config)
    assert str(error.value).startswith(message) or message in str(error.value)


def test_negative_numbers_in_any_notation_reach_the_range_check(tmp_path, capsys):
    assert study_main("studies.demo", Demo, _run_demo(), ["--out", str(tmp_path / "r"), "--time-limit", "-1e-9"]) == 2
    assert capsys.readouterr().err == "demo: error: --time-limit must be > 0 s (got -1e-09)\n"


def test_a_malformed_option_returns_2_with_one_line(tmp_path, capsys):
    assert study_main("studies.demo", Demo, _run_demo(), ["--out", str(tmp_path / "r"), "--knots", "abc"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("demo: error: argument --knots: 'abc' is not an integer")


def _run_demo(fail=None):
    def run(config, out):
        if fail is not None:
            raise fail
        return {"knots": config.knots}

    return run


def test_a_workbench_error_is_one_line_with_exit_status_2_and_a_traceback_only_with_debug(tmp_path, capsys):
    run = _run_demo(StudyError("clip.bvh, frame 12: NaN in the hips"))
    assert study_main("studies.demo", Demo, run, ["--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err == "demo: error: clip.bvh, frame 12: NaN in the hips\n"
    with pytest.raises(StudyError):
        study_main("studies.demo", Demo, run, ["--out", str(tmp_path / "r"), "--debug"])


def test_an_unexpected_exception_is_one_line_too(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("WORKBENCH_DEBUG", raising=False)
    assert study_main("studies.demo", Demo, _run_demo(ZeroDivisionError("boom")), ["--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ZeroDivisionError: boom" in err and "--debug" in err


def test_a_bad_out_is_refused_before_run_is_called(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    called = []
    assert study_main("studies.demo", Demo, lambda c, o: called.append(1), ["--out", str(tmp_path / "file")]) == 2
    assert not called and "existing file" in capsys.readouterr().err
