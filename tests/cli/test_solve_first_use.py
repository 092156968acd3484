"""vsbench solve on an empty numba cache: the kernels run interpreted (numba is never imported) and the JSON
is the solution the compiled kernels give in this process."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.realtime     # a child process

ROOT = Path(__file__).resolve().parents[2]


def test_cold_solve_runs_interpreted_without_importing_numba(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "VSBENCH_JIT": "auto",
           "VSBENCH_JIT_BACKGROUND": "0",    # no compiler in the background of the suite
           "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "host.cli.main", "solve", "rod-driven",
                           "--preset", "yang-sma", "--displacements", "4,-2,-2,2,-4,2", "--tip-load", "-1,0,0"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    imported = [line.rsplit("|", 1)[-1].strip() for line in done.stderr.splitlines() if line.startswith("import time")]
    assert "models.rod_driven.kernels" in imported
    assert not [m for m in imported if m == "numba" or m.startswith("numba.")]
    assert not list((tmp_path / "numba").glob("vsbench-jit-*"))     # no stamp, no compiler lock

    from models import registry
    from models.rod_driven import RodDrivenInputs

    robot = registry.preset("rod-driven", "yang-sma")
    inputs = RodDrivenInputs(displacements_m=(4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 2e-3), tip_force_n=(-1.0, 0.0, 0.0))
    compiled = registry.solve("rod-driven", robot, inputs)
    out = json.loads(done.stdout)
    assert out["converged"] and out["iterations"] == compiled.iterations
    np.testing.assert_allclose(out["tip"], compiled.tip_position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["shape"], compiled.shape, rtol=0, atol=1e-9)
