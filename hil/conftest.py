"""Fixtures of the HIL suite (``pytest hil``): links, the independent listener, the simulator process.

Links are fresh per test (unique ff11:: group and port; a new pty pair), closed after it.  ``vcan`` tests
skip with the kernel's reason where there is no SocketCAN.  A scenario whose other half is missing (the
simulator's ``vsbench sim``, the runner's ``vsbench run``, a bench file) fails naming what is missing.
"""
from __future__ import annotations

import os
import uuid

import pytest

from hil.harness import BENCHES, LinkUnavailable, module_available, open_link
from hil.listener import Listener

# The simulators these tests start compile the models' kernels before their first heartbeat (as tests/conftest.py
# has it for the rest of the suite): no interpreted plant, no background compiler while timing is measured.
os.environ.setdefault("VSBENCH_JIT", "numba")


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item):
    """A link this machine cannot make (no SocketCAN vcan0) skips the test with the kernel's reason."""
    try:
        return (yield)
    except LinkUnavailable as exc:
        pytest.skip(str(exc))


def need_module(module: str, owner: str) -> None:
    """Fail the calling test, naming ``module``, when it cannot be imported."""
    if not module_available(module):
        pytest.fail(f"{module} is missing ({owner}'s area)")


def need_simulator(process: bool = True) -> None:
    """The Simulator class; with ``process`` also ``vsbench sim`` (host/cli/cmd_sim.py)."""
    need_module("firmware_sim.simulator", "simulator helper")
    if process:
        need_module("host.cli.cmd_sim", "simulator helper")


def need_runner() -> None:
    if not (module_available("host.run.runner") or module_available("host.runner")):
        pytest.fail("the sequence runner (host/run/runner.py) is missing")
    need_module("host.cli.cmd_run", "runner helper")


def need_bench(name: str):
    path = BENCHES / f"{name}.toml"
    if not path.exists():
        pytest.fail(f"benches/{name}.toml is missing")
    return path


@pytest.fixture
def virtual_channel() -> str:
    """A python-can ``virtual`` channel name unique to this test."""
    return f"vsbench-hil-{uuid.uuid4().hex[:12]}"


@pytest.fixture
def udp_link():
    link = open_link("udp_multicast")
    yield link
    link.close()


@pytest.fixture
def listener(udp_link):
    with Listener("udp_multicast", udp_link.host_channel, udp_link.port) as ear:
        yield ear
