"""The package's public namespace: every name a module exports is reachable from its subpackage and from ``workbench``."""

import ast
import importlib
import pathlib
import subprocess
import sys

import pytest

import workbench

ROOT = pathlib.Path(workbench.__file__).parent
PACKAGES = sorted(p.name for p in ROOT.iterdir() if (p / "__init__.py").exists())
# Figures and the compiled kernels are imported by name where used, not from the top level.
NOT_AT_TOP = {"plots", "marionette.kernel"}


def _exported(path: pathlib.Path) -> list:
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            return [e.value for e in node.value.elts]
    return []


def test_the_library_is_in_subpackages_only():
    assert sorted(p.stem for p in ROOT.glob("*.py")) == ["__init__", "errors", "lazy"]
    assert {"warps", "systems", "optim", "marionette", "mocap", "puppet", "compare", "study", "plots"} <= set(PACKAGES)


def test_every_listed_name_resolves():
    for name in workbench.__all__:
        assert getattr(workbench, name) is not None, name


@pytest.mark.parametrize("package", PACKAGES)
def test_each_subpackage_lists_exactly_its_modules_public_names(package):
    # tools/gen_init.py writes the __init__ files; this fails when a module gains a public name without it.
    subpackage = importlib.import_module(f"workbench.{package}")
    expected = {}
    for path in sorted((ROOT / package).glob("*.py")):
        if path.stem != "__init__":
            expected.update({name: f"workbench.{package}.{path.stem}" for name in _exported(path)})
    assert set(subpackage.__all__) == set(expected)
    for name, module in expected.items():
        assert getattr(subpackage, name) is getattr(importlib.import_module(module), name), name
        inner = f"{package}.{module.rsplit('.', 1)[1]}"
        if package not in NOT_AT_TOP and inner not in NOT_AT_TOP:
            assert getattr(workbench, name) is getattr(subpackage, name), name


def test_importing_the_package_pulls_in_no_plotting():
    code = "import sys, workbench; from workbench import Transcription; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
