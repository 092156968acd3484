"""models.jit: the interpreted and the compiled kernels give the same solutions, switching rebinds every kernel
reference in models.*, and first use picks the interpreted form until the robot's ready stamp exists."""
from __future__ import annotations

import sys

import numpy as np
import pytest

from models import jit, jit_warmup

# The first warm-up problem of each robot (vsbench solve's default inputs), plus the cheap plant re-solves.
CASES = [(robot, 0) for robot in jit.ROBOTS] + [("rod-driven", 1), ("tendon", 1)]


@pytest.fixture
def compiled_after():
    """Whatever a test switches to, the process is back on the compiled kernels afterwards."""
    yield
    jit.use_compiled()


def _solve(robot: str, index: int):
    """Warm-up problem ``index`` of ``robot``, from the solution of the problems before it."""
    guess = None
    for i, (_label, solve) in enumerate(jit_warmup.problems(robot)):
        guess = solve(guess)
        if i == index:
            return guess
    raise IndexError(index)


@pytest.mark.parametrize("robot,index", CASES)
def test_interpreted_and_compiled_kernels_give_the_same_solution(robot, index, compiled_after):
    jit.use_compiled()
    compiled = _solve(robot, index)
    jit.use_python()
    assert jit.mode() == "python"
    interpreted = _solve(robot, index)
    assert compiled.converged and interpreted.converged
    assert interpreted.iterations == compiled.iterations
    np.testing.assert_allclose(interpreted.tip_position, compiled.tip_position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(interpreted.shape, compiled.shape, rtol=0, atol=1e-9)
    np.testing.assert_allclose(interpreted.tip_rotation, compiled.tip_rotation, rtol=0, atol=1e-9)


def _kernel_globals():
    """(module, name, value) of every models.* global that is a numba dispatcher or a registered kernel."""
    from numba.core.dispatcher import Dispatcher

    plain = {id(k.py_func) for k in jit._kernels}
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith("models"):
            continue
        for attr, value in vars(module).items():
            if isinstance(value, Dispatcher) or id(value) in plain:
                yield name, attr, value


def test_switching_rebinds_every_kernel_reference(compiled_after):
    from numba.core.dispatcher import Dispatcher

    for robot in jit.ROBOTS:        # import every kernel module (and the modules that import kernels by name)
        list(jit_warmup.problems(robot))
    import models.cosserat.bvp_reference  # noqa: F401
    jit.use_python()
    refs = list(_kernel_globals())
    assert len(refs) >= len(jit._kernels)
    left = [f"{m}.{a}" for m, a, v in refs if isinstance(v, Dispatcher)]
    assert not left, f"still compiled in python mode: {left}"
    assert any(m == "models.pam.muscle" and a == "bladder_force_n" for m, a, _ in refs)   # imported by name
    jit.use_compiled()
    left = [f"{m}.{a}" for m, a, v in _kernel_globals() if not isinstance(v, Dispatcher)]
    assert not left, f"still interpreted in numba mode: {left}"


def test_first_use_interpreted_until_the_stamp_exists(tmp_path, monkeypatch, compiled_after):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv(jit.MODE_ENV, "auto")
    monkeypatch.setenv(jit.BACKGROUND_ENV, "0")
    assert jit.first_use("pam-cosserat") == "python"
    assert jit.mode() == "python"
    jit.use_compiled()
    jit.stamp_path("pam").write_text("ready\n")
    assert jit.first_use("pam-cosserat") == "numba"
    assert jit.first_use("erem") == "python"        # stamps are per robot
    monkeypatch.setenv(jit.MODE_ENV, "numba")
    assert jit.first_use("erem") == "numba"
    assert jit.first_use("no-such-robot") == "numba"


def test_a_long_running_process_switches_when_the_stamp_appears(tmp_path, monkeypatch, compiled_after):
    import time

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv(jit.MODE_ENV, "auto")
    monkeypatch.setenv(jit.BACKGROUND_ENV, "0")
    monkeypatch.setattr(jit, "STAMP_POLL_S", 0.02)
    assert jit.first_use("rod-driven", long_running=True) == "python"
    time.sleep(0.2)
    assert jit.mode() == "python"
    jit.stamp_path("rod-driven").write_text("ready\n")
    deadline = time.monotonic() + 30.0
    while jit.mode() != "numba" and time.monotonic() < deadline:
        time.sleep(0.02)
    assert jit.mode() == "numba"


def test_a_stale_lock_does_not_block_the_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    lock = jit.lock_path()
    lock.write_text("999999999\n")            # a pid that cannot exist: a compiler that died
    assert jit.compiler_pid() is None
    assert jit._take_lock(lock)
    assert jit.compiler_pid() is not None     # ours now
    assert not jit._take_lock(lock)           # a second compiler backs off
