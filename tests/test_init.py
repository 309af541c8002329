"""The package's public namespace: every name a module exports is reachable from ``workbench``."""

import ast
import importlib
import pathlib

import workbench

ROOT = pathlib.Path(workbench.__file__).parent


def test_every_listed_name_resolves():
    for name in workbench.__all__:
        assert getattr(workbench, name) is not None, name


def test_namespace_is_in_sync_with_the_modules():
    # tools/gen_init.py writes workbench/__init__.py; this fails when a module gains a public name without it.
    listed = set(workbench.__all__)
    for path in ROOT.glob("*.py"):
        module = importlib.import_module(f"workbench.{path.stem}") if path.stem != "__init__" else None
        if module is None or "plot" in path.stem or "meshcat" in path.stem or path.stem == "marionette_kernel":
            continue
        tree = ast.parse(path.read_text())
        exported = [n for node in tree.body if isinstance(node, ast.Assign)
                    for t in node.targets if getattr(t, "id", None) == "__all__" for n in module.__all__]
        assert set(exported) <= listed, (path.stem, set(exported) - listed)


def test_importing_the_package_pulls_in_no_plotting():
    import subprocess
    import sys

    code = "import sys, workbench; from workbench import Transcription; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
