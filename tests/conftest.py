"""Shared test fixtures."""
from __future__ import annotations

import uuid

import pytest


@pytest.fixture
def virtual_channel() -> str:
    """A python-can ``virtual`` channel name unique to this test."""
    return f"vsbench-test-{uuid.uuid4().hex[:12]}"
