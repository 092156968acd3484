"""Shared helper of the tracker tests: an embedded run composed as ``vsbench run`` does it (simulator and
host on one SimClock, python-can virtual bus), keeping the simulator so that tests can read its truth."""
from __future__ import annotations

import json
import re
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OPTITRACK = ROOT / "benches" / "isbister-endoscope-optitrack.toml"


def bench_variant(tmp: Path, drop_frame: bool = False, tracker_extra: str = "") -> Path:
    """A copy of the OptiTrack bench in ``tmp``: without its fixed registration (``drop_frame``), and/or with
    lines added to its ``[devices.tracker]`` table."""
    text = OPTITRACK.read_text()
    if drop_frame:
        text = re.sub(r"\[devices\.tracker\.frame\].*?(?=\[devices\.model\])", "", text, flags=re.DOTALL)
    if tracker_extra:
        text = text.replace("[devices.tracker]\n", "[devices.tracker]\n" + tracker_extra + "\n", 1)
    path = tmp / "bench.toml"
    path.write_text(text)
    return path


def write_sequence(tmp: Path, bench: Path, steps: str, name: str = "tracker-test") -> Path:
    path = tmp / f"{name}.toml"
    path.write_text(f'[sequence]\nname = "{name}"\nbench = "{bench}"\n\n{steps}')
    return path


def run_embedded(sequence: Path, out: Path, faults=None, seed: int = 0):
    """(RunResult, Simulator, summary dict, events list) of one embedded run."""
    import can

    from firmware_sim.simulator import Simulator
    from host.node import HostNode
    from host.run import Runner, SimOperator
    from host.rundir import RunDir
    from host.sequence import load_sequence
    from protocol.clock import SimClock

    seq, bench = load_sequence(sequence)
    channel = f"trackers-{uuid.uuid4().hex[:10]}"
    clock = SimClock()
    sim_bus = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    host_bus = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
    sim = Simulator(bench, sim_bus, clock, seed=seed, faults=faults)
    rundir = RunDir(out)
    node = HostNode(bench, host_bus, clock, rundir.frames, tick=sim.step_until)
    try:
        result = Runner(bench, seq, node, rundir, SimOperator(sim), mode="embedded").run()
    finally:
        node.close()
        sim_bus.shutdown()
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    return result, sim, json.loads((out / "summary.json").read_text()), events


def read_csv(path: Path) -> list[dict]:
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
