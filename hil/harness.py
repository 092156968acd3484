"""Process harness: the simulator (and the host) as their own processes on a real transport.

    with open_link("udp_multicast") as link:                    # unique ff11:: group + port
        with SimProcess(bench_path, link, seed=1) as sim:        # `vsbench sim ...`, waits for its ready line
            ...                                                  # host on link.host_config(), listener on link
    # on exit: SIGTERM, then SIGKILL after a bounded wait; always reaped; pty relays closed

Links: ``udp_multicast`` (an interface-local ``ff11::/16`` group unique per link, random port),
``slcan`` (a :class:`protocol.pty_pair.PtyPair`: the simulator on one end, the host on the other; no third
party can listen on a serial line), ``socketcan`` (``vcan0``; :func:`require_socketcan` raises
:class:`LinkUnavailable` with the kernel's reason where there is none: the HIL tests skip on it).
The operator who hangs tip loads is the simulator process: :func:`load_socket_path` gives a private Unix
socket path for ``vsbench sim --load-socket`` and ``vsbench run --load-socket`` (``protocol.load_channel``).
Every wait here has a timeout.
"""
from __future__ import annotations

import os
import random
import sys
import tempfile
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from firmware_sim.process import (
    READY_TIMEOUT_S,
    ROOT,
    STOP_TIMEOUT_S,
    HarnessError,
    ManagedProcess,
    child_env,
    is_ready_line,
    vsbench_argv,
)
from firmware_sim.process import SimProcess as _SimProcess
from protocol.load_channel import check_socket_path
from protocol.transport import BusConfig, check_local_group, socketcan_available

BENCHES = ROOT / "benches"
EXAMPLES = ROOT / "examples"
__all__ = ["READY_TIMEOUT_S", "STOP_TIMEOUT_S", "HarnessError", "ManagedProcess", "child_env", "is_ready_line",
           "vsbench_argv", "SimProcess", "HostProcess", "FuzzProcess", "Link", "open_link", "unique_group",
           "random_port", "require_socketcan", "LinkUnavailable", "load_socket_path"]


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


class LinkUnavailable(HarnessError):
    """This machine cannot make the link asked for (no SocketCAN ``vcan0``); the text is the kernel's reason."""


def require_socketcan(channel: str = "vcan0") -> None:
    """:class:`LinkUnavailable` with the kernel's reason when ``channel`` is not a usable SocketCAN interface."""
    ok, reason = socketcan_available(channel)
    if not ok:
        raise LinkUnavailable(reason)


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


class SimProcess(_SimProcess):
    """``vsbench sim --bench FILE`` on ``link`` in real time, as its own process; ready when its bus is open."""

    def __init__(self, bench: str | Path, link: Link, **kwargs) -> None:
        super().__init__(bench, link.cli_args("sim"), **kwargs)


@contextmanager
def load_socket_path():
    """A fresh Unix socket path for the operator's load channel, short enough for ``AF_UNIX``, in a private
    temporary directory (mode 0700) removed afterwards."""
    folder = Path(tempfile.mkdtemp(prefix="vsb-op-"))
    path = folder / "load.sock"
    try:
        yield check_socket_path(path)
    finally:
        if os.path.lexists(path):
            os.unlink(path)      # a simulator killed before it removed its socket
        folder.rmdir()


class HostProcess(ManagedProcess):
    """``vsbench run SEQUENCE --realtime`` on ``link`` as its own process (returns at once; see ``wait``).
    ``load_socket``: tip loads go to the simulator serving that load channel (``--load-socket``)."""

    def __init__(self, sequence: str | Path, link: Link, out_dir: str | Path, *, bench: str | Path | None = None,
                 seed: int = 0, extra: list[str] | None = None, load_socket: str | Path | None = None) -> None:
        argv = vsbench_argv("run", str(sequence), "--out", str(out_dir), *link.cli_args("host"), "--realtime",
                            "--seed", str(seed))
        if bench is not None:
            argv += ["--bench", str(bench)]
        if load_socket is not None:
            argv += ["--load-socket", str(load_socket)]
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
        argv = [
            sys.executable,
            "-m",
            "hil.fuzz",
            *link.cli_args("host"),
            "--count",
            str(count),
            "--rate",
            f"{rate_hz:g}",
            "--burst",
            str(burst),
            "--seed",
            str(seed),
            "--max-duration",
            f"{max_duration_s:g}",
            "--start-delay",
            f"{start_delay_s:g}",
        ]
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
