"""Start-up as users feel it: what `vsbench --help`, a preset load and a simulator plant import pull in.

Measured costs on the 2-core reference VM: scipy.optimize 0.7 s, numba 0.4 s, cantools + DBC 0.5-1.2 s.  These
tests check the modules, not the seconds (timing belongs in benchmarks)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def loaded_after(code: str, *modules: str) -> dict:
    probe = f"import sys, json\n{code}\nprint(json.dumps({{m: m in sys.modules for m in {list(modules)!r}}}))"
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_imports_no_numerics_and_no_can_stack():
    code = ("from host.cli.main import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    got = loaded_after(code, "numpy", "scipy", "numba", "cantools", "can")
    assert not any(got.values()), got


@pytest.mark.parametrize("code", [
    "from models.rod_driven import preset; preset('yang-sma')",
    "from models.tendon import preset; preset('isbister-endoscope')",
    "import firmware_sim.simulator, firmware_sim.plant.tendon, firmware_sim.plant.rod_driven",
])
def test_presets_and_plants_do_not_import_the_optimisers(code):
    assert loaded_after(code, "scipy.optimize") == {"scipy.optimize": False}
