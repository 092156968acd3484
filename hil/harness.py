"""Process harness: the simulator (and the host) as their own processes on a real transport.

    with open_link("udp_multicast") as link:                    # unique ff11:: group + port
        with SimProcess(bench_path, link, seed=1) as sim:        # `vsbench sim ...`, waits for its ready line
            ...                                                  # host on link.host_config(), listener on link
    # on exit: SIGTERM, then SIGKILL after a bounded wait; always reaped; pty relays closed

Links: ``udp_multicast`` (an interface-local ``ff11::/16`` group unique per link, random port),
``slcan`` (a :class:`protocol.pty_pair.PtyPair`: the simulator on one end, the host on the other; no third
party can listen on a serial line), ``socketcan`` (``vcan0``; :func:`require_socketcan` skips with the
kernel's reason where there is none).  Every wait here has a timeout.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from protocol.transport import BusConfig, check_local_group, socketcan_available

ROOT = Path(__file__).resolve().parents[1]
BENCHES = ROOT / "benches"
EXAMPLES = ROOT / "examples"
READY_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 5.0


class HarnessError(RuntimeError):
    """A process that did not start, did not get ready or died; the text carries its stderr tail."""


def unique_group() -> str:
    """An interface-local IPv6 multicast group (``ff11::/16``) unique to the caller."""
    h = uuid.uuid4().hex
    group = "ff11:" + ":".join(h[i:i + 4] for i in range(0, 28, 4))
    check_local_group(group)
    return group


def random_port() -> int:
    return random.randint(40000, 60000)


@dataclass
class Link:
    """One transport between the simulator process and the host.

    ``sim_channel`` / ``host_channel`` differ only for slcan (the two ends of a pty pair).
    ``listenable``: a third, independent party can receive the traffic (udp_multicast, socketcan).
    """

    interface: str
    sim_channel: str
    host_channel: str
    port: int = 43113
    listenable: bool = True
    _pty: object = field(default=None, repr=False)

    def host_config(self) -> BusConfig:
        return BusConfig(self.interface, self.host_channel, port=self.port)

    def sim_config(self) -> BusConfig:
        return BusConfig(self.interface, self.sim_channel, port=self.port, slcan_adapter=True)

    def cli_args(self, side: str = "host") -> list[str]:
        """``--interface/--channel[/--port]`` for a vsbench subcommand on ``side`` ("host" or "sim")."""
        channel = self.host_channel if side == "host" else self.sim_channel
        args = ["--interface", self.interface, "--channel", channel]
        if self.interface == "udp_multicast":
            args += ["--port", str(self.port)]
        return args

    def close(self) -> None:
        if self._pty is not None:
            self._pty.close()
            self._pty = None

    def __enter__(self) -> "Link":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def require_socketcan(channel: str = "vcan0") -> None:
    """Skip the calling test with the kernel's reason when ``channel`` is not a usable SocketCAN interface."""
    ok, reason = socketcan_available(channel)
    if not ok:
        import pytest

        pytest.skip(reason)


def open_link(interface: str) -> Link:
    """A fresh link of ``interface``: udp_multicast (unique group + port), slcan (pty pair), socketcan (vcan0)."""
    if interface == "udp_multicast":
        group = unique_group()
        return Link("udp_multicast", group, group, port=random_port())
    if interface == "slcan":
        from protocol.pty_pair import PtyPair

        pty = PtyPair()
        return Link("slcan", pty.paths[1], pty.paths[0], listenable=False, _pty=pty)
    if interface == "socketcan":
        require_socketcan("vcan0")
        return Link("socketcan", "vcan0", "vcan0")
    raise ValueError(f"interface {interface!r}: HIL links are udp_multicast, slcan or socketcan")


def child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("MPLBACKEND", "Agg")
    return env


class ManagedProcess:
    """A child process whose stdout/stderr are read by threads (no pipe can fill), stopped and reaped
    with bounded waits.  ``lines("stderr")`` gives what it printed so far."""

    def __init__(self, argv: list[str], name: str, cwd: Path = ROOT) -> None:
        self.argv, self.name = list(argv), name
        self._out: dict[str, list[str]] = {"stdout": [], "stderr": []}
        self._cond = threading.Condition()
        self.started_wall = time.time()
        self.proc = subprocess.Popen(self.argv, cwd=cwd, env=child_env(), stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        self._readers = [threading.Thread(target=self._read, args=(getattr(self.proc, s), s), daemon=True,
                                          name=f"{name}-{s}") for s in ("stdout", "stderr")]
        for r in self._readers:
            r.start()

    def _read(self, stream, which: str) -> None:
        for line in stream:
            with self._cond:
                self._out[which].append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    def lines(self, which: str = "stderr") -> list[str]:
        with self._cond:
            return list(self._out[which])

    def text(self, which: str = "stderr") -> str:
        return "\n".join(self.lines(which))

    def tail(self, n: int = 25) -> str:
        err = self.lines("stderr")[-n:]
        out = self.lines("stdout")[-n:]
        return f"--- {self.name} stderr (tail) ---\n" + "\n".join(err) + \
               f"\n--- {self.name} stdout (tail) ---\n" + "\n".join(out)

    def wait_for_line(self, predicate, timeout_s: float, which: str = "stderr") -> str:
        """The first line satisfying ``predicate``; :class:`HarnessError` on timeout or exit."""
        deadline = time.monotonic() + timeout_s
        seen = 0
        with self._cond:
            while True:
                lines = self._out[which]
                for line in lines[seen:]:
                    if predicate(line):
                        return line
                seen = len(lines)
                if self.proc.poll() is not None and not any(r.is_alive() for r in self._readers):
                    raise HarnessError(f"{self.name} exited with code {self.proc.returncode} before it was "
                                       f"ready\n{self.tail()}")
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise HarnessError(f"{self.name}: no ready line within {timeout_s:g} s\n{self.tail()}")
                self._cond.wait(min(remaining, 0.1))

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def signal(self, sig: int) -> None:
        if self.alive():
            self.proc.send_signal(sig)

    def kill(self) -> float:
        """SIGKILL now; returns the wall time (``time.time()``) it was sent."""
        t = time.time()
        if self.alive():
            self.proc.kill()
        return t

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """SIGTERM, wait up to ``timeout_s``, then SIGKILL; always reaps.  Returns the exit code."""
        if self.alive():
            self.proc.send_signal(signal.SIGTERM)
            if self.wait(timeout_s) is None:
                self.proc.kill()
        rc = self.proc.wait(STOP_TIMEOUT_S)
        for r in self._readers:
            r.join(timeout=2.0)
        return rc

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def vsbench_argv(*args: str) -> list[str]:
    return [sys.executable, "-m", "host.cli.main", *args]


def is_ready_line(line: str) -> bool:
    return "ready" in line.lower()


class SimProcess(ManagedProcess):
    """``vsbench sim --bench FILE`` on ``link`` in real time, as its own process; ready when its bus is open."""

    def __init__(self, bench: str | Path, link: Link, *, seed: int = 0, duration_s: float | None = None,
                 extra: list[str] | None = None, ready_timeout_s: float = READY_TIMEOUT_S,
                 wait: bool = True) -> None:
        argv = vsbench_argv("sim", "--bench", str(bench), *link.cli_args("sim"), "--seed", str(seed))
        if duration_s is not None:
            argv += ["--duration", f"{duration_s:g}"]
        argv += list(extra or [])
        super().__init__(argv, name=f"sim[{Path(bench).stem}]")
        self.ready_line, self.ready_wall = None, None
        if wait:
            self.wait_ready(ready_timeout_s)

    def wait_ready(self, timeout_s: float = READY_TIMEOUT_S) -> str:
        """Block until the simulator printed its ready line (its bus is open); stops it on failure."""
        if self.ready_line is None:
            try:
                self.ready_line = self.wait_for_line(is_ready_line, timeout_s)
            except BaseException:
                self.stop()
                raise
            self.ready_wall = time.time()
        return self.ready_line


class HostProcess(ManagedProcess):
    """``vsbench run SEQUENCE --realtime`` on ``link`` as its own process (returns at once; see ``wait``)."""

    def __init__(self, sequence: str | Path, link: Link, out_dir: str | Path, *, bench: str | Path | None = None,
                 seed: int = 0, extra: list[str] | None = None) -> None:
        argv = vsbench_argv("run", str(sequence), "--out", str(out_dir), *link.cli_args("host"), "--realtime",
                            "--seed", str(seed))
        if bench is not None:
            argv += ["--bench", str(bench)]
        argv += list(extra or [])
        super().__init__(argv, name=f"host[{Path(sequence).stem}]")
        self.out_dir = Path(out_dir)


def module_available(name: str) -> bool:
    """True when ``name`` can be imported (another helper's module may not have landed yet)."""
    import importlib.util

    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:
        return False


class FuzzProcess(ManagedProcess):
    """``python -m hil.fuzz`` on ``link`` (its own process, so its pacing does not compete with the receivers
    for the GIL).  ``result(timeout_s)`` waits for it and returns its JSON report."""

    def __init__(self, link: Link, *, count: int, rate_hz: float = 5000.0, burst: int = 50, seed: int = 0,
                 targets: list[tuple[str, int]] = (), max_duration_s: float = 10.0, start_delay_s: float = 0.2) -> None:
        argv = [sys.executable, "-m", "hil.fuzz", *link.cli_args("host"), "--count", str(count), "--rate", f"{rate_hz:g}",
                "--burst", str(burst), "--seed", str(seed), "--max-duration", f"{max_duration_s:g}",
                "--start-delay", f"{start_delay_s:g}"]
        for cls, node in targets:
            argv += ["--target", f"{cls}:{node}"]
        super().__init__(argv, name="fuzz")
        self.wait_for_line(is_ready_line, READY_TIMEOUT_S)

    def result(self, timeout_s: float = 30.0) -> dict:
        import json

        rc = self.wait(timeout_s)
        if rc != 0:
            self.stop()
            raise HarnessError(f"fuzz exited with {rc}\n{self.tail()}")
        for r in self._readers:
            r.join(timeout=2.0)
        return json.loads(self.lines("stdout")[-1])
