"""The firmware's integer-only float32 helpers (firmware/core/fw_f32.c) against exact rational arithmetic:
conversions to and from fixed point, the scaled product and the quotient the load cell uses, and the
ordering the range checks use, on a few thousand random values."""
from __future__ import annotations

import random
import struct
import subprocess
from fractions import Fraction
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORE = ROOT / "firmware" / "core"


def _value(bits: int) -> Fraction:
    return Fraction(struct.unpack("<f", struct.pack("<I", bits))[0])


def _bits(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def _round_half_away(x: Fraction) -> int:
    n = int(abs(x) + Fraction(1, 2))
    return n if x >= 0 else -n


def _is_nearest_f32(bits: int, exact: Fraction) -> bool:
    """``bits`` is a float32 nearest to ``exact`` (no other float32 is strictly closer)."""
    import numpy as np

    f = np.frombuffer(np.uint32(bits).tobytes(), np.float32)[0]
    err = abs(Fraction(float(f)) - exact)
    for direction in (np.float32(np.inf), np.float32(-np.inf)):
        other = np.nextafter(f, direction)
        if abs(Fraction(float(other)) - exact) < err:
            return False
    return True


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    import shutil

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no system C compiler")
    exe = tmp_path_factory.mktemp("f32") / "f32_check"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", f"-I{CORE}", str(CORE / "fw_f32.c"),
                    str(Path(__file__).with_name("f32_check.c")), "-o", str(exe)], check=True)

    def run(lines: list[str]) -> list[str]:
        out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, check=True)
        return out.stdout.split()

    return run


def _random_floats(rng: random.Random, n: int) -> list[float]:
    vals = [0.0, 1.0, -1.0, 0.1, 0.01, 1.1696e-6, 15000.25, -0.005, 0.02, 2.5, 600.0, 8388607.0]
    while len(vals) < n:
        vals.append(rng.choice([-1, 1]) * 10 ** rng.uniform(-7, 7))
    return [struct.unpack("<f", struct.pack("<f", v))[0] for v in vals]


def test_to_fixed_point_rounds_like_exact_arithmetic(harness):
    rng = random.Random(1)
    cases = [(_bits(v), m) for v in _random_floats(rng, 1500) for m in [rng.choice([1, 16, 1000, 10**6, 10**9])]]
    got = harness([f"to_fx {b:08x} {m}" for b, m in cases])
    for (b, m), g in zip(cases, got, strict=True):
        exact = _round_half_away(_value(b) * m)
        assert int(g) == max(-(2**31 - 1), min(2**31 - 1, exact)), (hex(b), m)


def test_from_fixed_point_is_the_nearest_float32(harness):
    rng = random.Random(2)
    cases = [(rng.randrange(-2**31 + 1, 2**31), rng.choice([1, 16, 1000, 10**6, 10**9])) for _ in range(1500)]
    cases += [(n, 1) for n in (1, -1, 3, 2**24 + 1, 2**31 - 1)]
    got = harness([f"from_fx {n} {d}" for n, d in cases])
    for (n, d), g in zip(cases, got, strict=True):
        assert _is_nearest_f32(int(g, 16), Fraction(n, d)), (n, d, g)


def test_scaled_product_and_quotient(harness):
    rng = random.Random(3)
    scales = _random_floats(rng, 600)
    prod = [(_bits(s), rng.randrange(-2**27, 2**27), 62500, 1) for s in scales if abs(s) < 1.0]
    got = harness([f"mul {b:08x} {x} {m} {d}" for b, x, m, d in prod])
    for (b, x, m, d), g in zip(prod, got, strict=True):
        exact = _value(b) * x * m / d
        if abs(exact) < 2**31 - 1:
            assert abs(int(g) - exact) <= 1 + abs(exact) * Fraction(1, 10**8), (hex(b), x)
    quot = [(_bits(v), rng.choice([-1, 1]) * rng.randrange(1, 2**28), 16) for v in scales]
    got = harness([f"div {b:08x} {n} {d}" for b, n, d in quot])
    for (b, n, d), g in zip(quot, got, strict=True):
        exact = _value(b) * d / n
        if exact != 0 and Fraction(2) ** -126 < abs(exact) < Fraction(3) * 10**38:
            assert _is_nearest_f32(int(g, 16), exact), (hex(b), n)


def test_ordering_is_the_numbers_ordering(harness):
    rng = random.Random(4)
    vals = _random_floats(rng, 400) + [-0.0]
    pairs = [(rng.choice(vals), rng.choice(vals)) for _ in range(1500)] + [(0.0, -0.0), (-0.0, 0.0)]
    got = harness([f"cmp {_bits(a):08x} {_bits(b)}" for a, b in pairs])
    for (a, b), g in zip(pairs, got, strict=True):
        assert int(g) == (a > b) - (a < b), (a, b)
