"""Test helpers of the view tests: an independent listener (plain python-can + cantools, none of vsbench's
host code) and an embedded run composed as ``vsbench run`` composes it, on a bus the listener can join."""
from __future__ import annotations

import threading
import time
from functools import lru_cache
from pathlib import Path

import can
import cantools

from protocol.spec import DBC_PATH

HERE = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def plain_db():
    return cantools.database.load_file(str(DBC_PATH))


class Witness:
    """Records every device heartbeat on ``channel``: ``states`` = {message name: (wall time, state name)},
    ``history`` [(wall time, message name, state)], ``bus_history`` the same with the frame's own timestamp
    (on a virtual bus of the embedded simulator: simulated time), and ``nmt`` [(wall, bus time, command)]."""

    def __init__(self, interface: str, channel: str, **kwargs) -> None:
        self.db = plain_db()
        self.bus = can.Bus(interface=interface, channel=channel, **kwargs)
        self.states: dict[str, tuple[float, str]] = {}
        self.history: list[tuple[float, str, str]] = []
        self.bus_history: list[tuple[float, str, str]] = []
        self.nmt: list[tuple[float, float, str]] = []
        self.host_frames = 0          # HOST_HEARTBEAT and HOST_NMT frames heard
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, name="witness", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.02)
            if msg is None or msg.is_error_frame:
                continue
            try:
                m = self.db.get_message_by_frame_id(msg.arbitration_id)
            except KeyError:
                continue
            now = time.monotonic()
            if m.name.startswith("HOST_"):
                self.host_frames += 1
            if m.name == "HOST_NMT":
                with self._lock:
                    self.nmt.append((now, msg.timestamp, str(m.decode(msg.data)["command"])))
                continue
            if not m.name.endswith("_HEARTBEAT") or m.name == "HOST_HEARTBEAT":
                continue
            state = str(m.decode(msg.data)["state"])
            with self._lock:
                self.states[m.name] = (now, state)
                self.history.append((now, m.name, state))
                self.bus_history.append((msg.timestamp, m.name, state))

    def snapshot(self) -> dict[str, str]:
        with self._lock:
            return {k: v[1] for k, v in self.states.items()}

    def wait_all(self, state: str, count: int, after: float, timeout_s: float, bus_time: bool = False):
        """Time at which ``count`` devices had each sent a heartbeat with ``state`` after ``after`` (the last
        of them; wall time, or with ``bus_time`` the frames' own timestamps), or None within ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                first: dict[str, float] = {}
                for t, name, s in (self.bus_history if bus_time else self.history):
                    if t >= after and s == state and name not in first:
                        first[name] = t
            if len(first) >= count:
                return max(first.values())
            time.sleep(0.01)
        return None

    def first_nmt(self, command: str, after: float) -> tuple[float, float] | None:
        """(wall time, bus time) of the first HOST_NMT ``command`` heard after wall time ``after``."""
        with self._lock:
            return next(((w, b) for w, b, c in self.nmt if w >= after and c == command), None)

    def states_since(self, after: float) -> set[str]:
        with self._lock:
            return {s for t, _, s in self.history if t >= after}

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.bus.shutdown()


class EmbeddedRun:
    """A sequence on the embedded simulator (simulated clock) with the page beside it, as ``vsbench run
    --view`` builds it, but on a named virtual channel and in a worker thread."""

    def __init__(self, sequence: Path, out: Path, channel: str, speed: float = 1.0) -> None:
        from firmware_sim.simulator import Simulator
        from host.node import HostNode
        from host.run import Runner, SimOperator
        from host.rundir import RunDir
        from host.sequence import load_sequence
        from host.view.attach import start_run_view
        from protocol.clock import SimClock
        from protocol.transport import BusConfig, open_bus

        self.sequence, self.bench = load_sequence(sequence)
        cfg = BusConfig("virtual", channel)
        clock = SimClock()
        self.sim_bus, self.host_bus = open_bus(cfg), open_bus(cfg)
        self.sim = Simulator(self.bench, self.sim_bus, clock, seed=0)
        self.rundir = RunDir(out)
        self.node = HostNode(self.bench, self.host_bus, clock, self.rundir.frames, tick=self.sim.step_until)
        self.runner = Runner(self.bench, self.sequence, self.node, self.rundir, SimOperator(self.sim), mode="embedded")
        self.view = start_run_view(self.runner, sim=self.sim, port=0, speed=speed)
        self.result = None
        self.thread = threading.Thread(target=self._run, name="embedded-run", daemon=True)

    @property
    def url(self) -> str:
        return self.view.server.url

    @property
    def base(self) -> str:
        return self.url.split("/?")[0]

    @property
    def token(self) -> str:
        return self.view.server.token

    def start(self) -> EmbeddedRun:
        self.thread.start()
        return self

    def _run(self) -> None:
        self.result = self.runner.run()

    def wait_running(self, timeout_s: float = 30.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            _, snap = self.view.publisher.box.latest()
            if snap is not None and all(d["state"] == "OPERATIONAL" for d in snap["devices"]) and snap["step"]:
                return
            time.sleep(0.05)
        raise AssertionError(f"the run did not start within {timeout_s:g} s")

    def close(self) -> None:
        if self.thread.is_alive():
            self.runner.request_stop("test teardown")
            self.thread.join(timeout=20.0)
        self.view.close()
        self.node.close()
        self.sim_bus.shutdown()
