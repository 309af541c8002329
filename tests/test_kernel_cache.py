"""The marionette's numba kernels compile once per checkout: a later process loads them from numba's disk cache."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.marionette import kernel

PROJECT = Path(__file__).resolve().parents[1]

CODE = """
import json
from studies.puppet import compile_kernels
compile_kernels()
from workbench.marionette import kernel as k
from workbench.optim import kkt_assembly
functions = {name: getattr(k, name)
             for name in ("residual_kernel", "residual_batch_kernel", "explicit_kernel", "residual_curvature_kernel")}
functions["assemble_kkt"] = kkt_assembly.assemble_kkt
print(json.dumps({name: [sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())]
                  for name, f in functions.items()}))
"""


def _counts() -> dict:
    done = subprocess.run([sys.executable, "-c", CODE], cwd=PROJECT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not kernel.AVAILABLE, reason="numba not installed: the numpy reference runs, nothing compiles")
def test_a_second_process_loads_the_kernels_from_the_cache_instead_of_compiling():
    _counts()  # compiles (first run on this checkout) or loads
    for name, (hits, misses) in _counts().items():
        assert (hits, misses) == (1, 0), (name, hits, misses)
