"""Regenerate workbench/__init__.py from the modules' own __all__ (run after adding a public name)."""

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1] / "workbench"
# Figures and meshcat stay out of the top-level namespace: they are imported by name where drawn.
SKIP = {"__init__", "marionette_kernel", "meshcat_render", "dancer_meshcat", "dancer_plot", "marionette_plot",
        "plot_core", "plot_warp_studies", "plot_warps", "puppet_plot", "sweep_plot"}

entries = []
for path in sorted(ROOT.glob("*.py")):
    if path.stem in SKIP:
        continue
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            entries += [(e.value, path.stem) for e in node.value.elts]

seen = {}
for name, module in entries:
    if name in seen:
        raise SystemExit(f"gen_init: {name!r} is exported by both workbench.{seen[name]} and workbench.{module}")
    seen[name] = module

lines = ['"""The warping workbench: time and output warping of control systems on Drake.', "",
         "Every public name is importable from here (``from workbench import Transcription``); the",
         "submodule is imported on first use, so ``import workbench`` stays light and never pulls in",
         "plotting or meshcat.  Figures live in ``workbench.*_plot`` / ``workbench.plot_*`` modules.",
         '"""', "", "from __future__ import annotations", "", "import importlib", "",
         "_LOCATION = {"]
lines += [f'    "{name}": "{module}",' for name, module in entries]
lines += ["}", "", "__all__ = sorted(_LOCATION)", "", "",
          "def __getattr__(name):", "    module = _LOCATION.get(name)", "    if module is None:",
          '        raise AttributeError(f"module \'workbench\' has no attribute {name!r}")',
          '    value = getattr(importlib.import_module(f"workbench.{module}"), name)',
          "    globals()[name] = value", "    return value", "", "",
          "def __dir__():", "    return sorted(set(globals()) | set(__all__))", ""]
(ROOT / "__init__.py").write_text("\n".join(lines))
print(f"{len(entries)} names")
