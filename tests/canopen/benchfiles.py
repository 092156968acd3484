"""Small CANopen bench files for the tests (absolute EDS paths into the repo)."""
from __future__ import annotations

from pathlib import Path

EDS = Path(__file__).resolve().parents[2] / "protocol" / "eds"
DRIVE_EDS, MODULE_EDS = EDS / "vsbench-cia402.eds", EDS / "vsbench-cia401.eds"

HEAD = """[bench]
name = "co-test"
robot = "rod-driven"
[bus]
interface = "virtual"
[host]
heartbeat_period_s = 0.02
control_rate_hz = 100.0
"""


def drive(name="rod11", node_id=1, mode="csp", eds=None, extra="", params=True):
    p = """[devices.params]
position_min = -0.05
position_max = 0.05
max_velocity = 0.01
""" if params else ""
    return f"""
[[devices]]
name = "{name}"
class = "motor"
role = "rod:{name}"
driver = "cia402"
{p}[devices.canopen]
node_id = {node_id}
eds = "{eds or DRIVE_EDS}"
mode = "{mode}"
counts_per_m = 2048000.0
{extra}"""


def loadcell(name="lc11", node_id=7, channel=1, eds=None):
    return f"""
[[devices]]
name = "{name}"
class = "loadcell"
role = "rodforce:{name}"
driver = "cia401"
[devices.canopen]
node_id = {node_id}
eds = "{eds or MODULE_EDS}"
channels = {{ input = {channel} }}
scale = {{ input = 0.003 }}
"""


def regulator(name="reg", node_id=7, output=1, monitor=5):
    return f"""
[[devices]]
name = "{name}"
class = "regulator"
role = "pam:{name}"
driver = "cia401"
[devices.params]
max_pressure = 150000.0
[devices.canopen]
node_id = {node_id}
eds = "{MODULE_EDS}"
channels = {{ output = {output}, monitor = {monitor} }}
scale = {{ output = 27.466, monitor = 27.466 }}
"""


def vsbench_motor(name="m0", node=0):
    return f"""
[[devices]]
name = "{name}"
class = "motor"
node = {node}
role = "rod:{name}"
"""


def write(tmp_path, *parts, head=HEAD) -> Path:
    p = tmp_path / "bench.toml"
    p.write_text(head + "".join(parts))
    return p
