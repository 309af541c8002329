"""Every study, benchmark and example follows one contract: a Config dataclass, ``run(config, out)``, a ``--help``
that lists every option with its default, and one line with exit status 2 for a bad option."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from pathlib import Path

import pytest

from workbench.study.cli import _shown, config_options

PROJECT = Path(__file__).resolve().parents[1]
NOT_STUDIES = {"__init__", "registry"}
# A module the puppet benchmark imports (CasADi + IPOPT on the puppet's program), not a benchmark of its own.
NOT_BENCHMARKS = {"__init__", "casadi_program", "puppet_stages"}
MODULES = sorted(
    [f"studies.{p.stem}" for p in (PROJECT / "studies").glob("*.py") if p.stem not in NOT_STUDIES]
    + [f"benchmarks.{p.stem}" for p in (PROJECT / "benchmarks").glob("*.py") if p.stem not in NOT_BENCHMARKS]
    + [f"examples.{p.stem}" for p in (PROJECT / "examples").glob("*.py") if p.stem != "__init__"]
)


def _config_type(module):
    """The module's own dataclass whose fields carry option rules (exactly one)."""
    found = [
        value
        for value in vars(module).values()
        if inspect.isclass(value)
        and dataclasses.is_dataclass(value)
        and value.__module__ == module.__name__
        and any("workbench" in f.metadata for f in dataclasses.fields(value))
    ]
    assert len(found) == 1, (module.__name__, found)
    return found[0]


@pytest.mark.parametrize("name", MODULES)
def test_each_has_a_config_a_run_of_config_and_out_and_a_main(name):
    module = importlib.import_module(name)
    _config_type(module)
    assert list(inspect.signature(module.run).parameters)[:2] == ["config", "out"]
    assert callable(module.main)


@pytest.mark.parametrize("name", MODULES)
def test_help_lists_every_option_with_its_default(name, capsys):
    module = importlib.import_module(name)
    config_type = _config_type(module)
    assert module.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps its lines
    default = config_type()
    for spec in config_options(config_type):
        if not spec.rules["command_line"]:
            continue
        flag = spec.name.upper() if spec.rules.get("positional") else spec.flag
        assert flag in shown, (name, flag)
        value = default
        for part in spec.path:
            value = getattr(value, part)
        if value is not None and not spec.rules.get("positional"):
            assert f"default: {_shown(value)}" in shown, (name, flag, _shown(value))


@pytest.mark.parametrize("name", MODULES)
def test_an_unknown_option_is_one_line_with_exit_status_2(name, capsys, tmp_path):
    module = importlib.import_module(name)
    argv = ["--out", str(tmp_path / "never"), "--no-such-option", "1"]
    if name == "studies.sweep":
        argv.insert(0, "spec.yaml")
    assert module.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--no-such-option" in err
    assert not (tmp_path / "never").exists()
