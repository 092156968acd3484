"""The load cell's averaging of its raw samples: the same float as ``float(np.mean(...))`` of the last
``averaging`` samples, bit for bit, whatever their number and values (24-bit counts, and integers or
floats no ADC gives, which go to numpy)."""
from __future__ import annotations

import random
from collections import deque
from types import SimpleNamespace

import numpy as np

from firmware_sim.loadcell import ADC_MAX, ADC_MIN, LoadCellFirmware


def _reference(samples: deque, n: int, offset: float) -> float:
    if not samples:
        return offset
    return float(np.mean(list(samples)[-n:]))


def _cell(values) -> SimpleNamespace:
    return SimpleNamespace(samples=deque(values, maxlen=64), config={"offset": 123.0})


def test_the_mean_of_adc_counts_is_numpys_bit_for_bit():
    rng = random.Random(5)
    for _ in range(20000):
        size = rng.randint(0, 64)
        wide = rng.random() < 0.5
        values = [rng.randint(ADC_MIN, ADC_MAX) if wide else rng.randint(-3000, 3000) for _ in range(size)]
        cell = _cell(values)
        n = rng.choice((1, 1, 2, 3, 7, 8, 9, 16, 17, 63, 64, 65, 100, rng.randint(1, 64)))
        got, want = LoadCellFirmware._mean_raw(cell, n), _reference(cell.samples, n, 123.0)
        assert np.float64(got).tobytes() == np.float64(want).tobytes(), (values, n)
        assert type(got) is float


def test_other_samples_and_counts_give_numpys_answer():
    cases = [([5, 7, 9], 0), ([5, 7, 9], -1), ([2 ** 60, 3, 2 ** 60 + 1], 3), ([2 ** 62, 1], 1),
             ([1.5, 2.25, 3], 2), ([np.int64(4), 5], 2), ([7.0], 1), ([], 3), ([-(2 ** 53), 2 ** 53 - 1, 1], 3)]
    for values, n in cases:
        cell = _cell(values)
        got, want = LoadCellFirmware._mean_raw(cell, n), _reference(cell.samples, n, 123.0)
        assert np.float64(got).tobytes() == np.float64(want).tobytes(), (values, n)
