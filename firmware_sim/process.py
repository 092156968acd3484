"""The simulator (or any vsbench command) as its own process: started, watched for its ready line, stopped.

    with SimProcess("benches/yang-sma.toml", ["--interface", "udp_multicast", "--channel", group,
                    "--port", "43113"], seed=1) as sim:       # `vsbench sim ...`, waits for its ready line
        ...
    # on exit: SIGTERM, then SIGKILL after a bounded wait; always reaped

:class:`ManagedProcess` reads the child's stdout and stderr on threads (no pipe can fill) and keeps them for
error messages; every wait has a timeout.  The HIL harness (``hil.harness``) builds its simulator, host and
fuzzer processes on these; tests of the simulator alone use :class:`SimProcess` directly.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
READY_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 5.0


class HarnessError(RuntimeError):
    """A process that did not start, did not get ready or died; the text carries its stderr tail."""


def child_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("MPLBACKEND", "Agg")
    # a simulator started here is timed (HIL scenarios, benchmarks): its plant compiles before the first heartbeat
    # instead of solving interpreted while models.jit's background compiler runs (VSBENCH_JIT=auto overrides)
    env.setdefault("VSBENCH_JIT", "numba")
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
    """``vsbench sim --bench FILE`` on the bus named by ``bus_args`` (``--interface I --channel C ...``) in real
    time, as its own process; ready when its bus is open (it prints its ready line).  ``load_socket``: it also
    serves the operator's load channel on that Unix socket (``vsbench sim --load-socket``)."""

    def __init__(self, bench: str | Path, bus_args: list[str], *, seed: int = 0, duration_s: float | None = None,
                 extra: list[str] | tuple = (), ready_timeout_s: float = READY_TIMEOUT_S,
                 wait: bool = True, load_socket: str | Path | None = None) -> None:
        argv = vsbench_argv("sim", "--bench", str(bench), *bus_args, "--seed", str(seed))
        if duration_s is not None:
            argv += ["--duration", f"{duration_s:g}"]
        if load_socket is not None:         # the simulator hangs the tip loads a host asks for there
            argv += ["--load-socket", str(load_socket)]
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
