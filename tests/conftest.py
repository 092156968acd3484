"""Shared test fixtures."""
from __future__ import annotations

import os
import uuid

import pytest

# Commands the tests start compile the models' kernels in-process, as before models.jit existed (no interpreted
# first use, no background compiler competing with the suite): tests/models/test_jit_modes.py covers that path.
os.environ.setdefault("VSBENCH_JIT", "numba")


@pytest.fixture
def virtual_channel() -> str:
    """A python-can ``virtual`` channel name unique to this test."""
    return f"vsbench-test-{uuid.uuid4().hex[:12]}"
