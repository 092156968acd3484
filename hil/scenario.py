"""One HIL scenario: the simulator process (optionally with faults) and the host process running a sequence,
on one link, watched by the independent listener; everything they left behind collected for the asserts.

    run = run_scenario(SEQUENCES / "yang-sma-hold.toml", BENCHES / "yang-sma.toml", link, tmp_path,
                       faults={"drop_rate": 0.05}, listener=ear)
    run.rc, run.summary["aborted"], run.events_of("reboot"), run.sim_stats["sent"], run.host_frames()

Bench variants (``params`` per device name, ``per_device`` keys) and the ``[faults]`` table are written to
``tmp`` (the repository's benches are never touched); the faults go to ``vsbench sim --faults FILE``.
The simulator process plays the operator who hangs tip loads (``apply_load``, ``measure_stiffness``): both
processes get one private load-channel socket (``hil.harness.load_socket_path``).
"""
from __future__ import annotations

import json
import re
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from hil.bench_variant import dumps, write_variant
from hil.harness import READY_TIMEOUT_S, HarnessError, HostProcess, Link, SimProcess, load_socket_path
from hil.plant_report import mark_run
from hil.udp_drops import process_socket_drops

SEQUENCES = Path(__file__).with_name("sequences")
_STOP_LINE = re.compile(r"stopped after ([\d.]+) s, (\d+) frames sent, (\d+) dropped, (\d+) malformed received")


@dataclass
class ScenarioRun:
    rc: int | None
    out: Path
    bench_path: Path
    summary: dict
    events: list[dict]
    host_stderr: str
    host_stdout: str
    sim_stderr: str
    sim_stats: dict
    host_started_wall: float
    host_ended_wall: float
    sim_ready_wall: float = 0.0
    sim_log: Path | None = None
    extra: dict = field(default_factory=dict)
    sim_socket_drops: int = 0        # datagrams the kernel dropped for the simulator's / host's bus socket
    host_socket_drops: int = 0

    @contextmanager
    def unless_frames_were_dropped(self):
        """Assertions in this block that fail are re-raised with the socket drop counts of both processes
        appended (a lost frame is the first suspect in a failed real-time scenario)."""
        try:
            yield
        except AssertionError as exc:
            if self.sim_socket_drops or self.host_socket_drops:
                raise AssertionError(f"{exc}\n(socket drops: simulator {self.sim_socket_drops}, "
                                     f"host {self.host_socket_drops})") from exc
            raise

    def events_of(self, kind: str) -> list[dict]:
        return [e for e in self.events if e.get("type") == kind]

    def describe(self) -> str:
        return (f"rc={self.rc} reason={self.summary.get('reason')!r}\n--- host stderr ---\n{self.host_stderr[-3000:]}"
                f"\n--- host stdout ---\n{self.host_stdout[-1500:]}\n--- sim stderr ---\n{self.sim_stderr[-2000:]}")


def sim_stats(stderr: str) -> dict:
    """Counts from ``vsbench sim``'s stop line (empty when it did not print one)."""
    m = None
    for m in _STOP_LINE.finditer(stderr):
        pass
    if m is None:
        return {}
    return {"duration_s": float(m.group(1)), "sent": int(m.group(2)), "dropped": int(m.group(3)),
            "malformed": int(m.group(4))}


def make_bench(src: Path, tmp: Path, *, params: dict[str, dict] | None = None,
               per_device: dict[str, dict] | None = None, name: str = "bench.toml") -> Path:
    """A bench variant: ``params[device]`` merged into that device's [devices.params]."""
    import tomllib

    data = tomllib.loads(Path(src).read_text())
    merged: dict[str, dict] = {k: dict(v) for k, v in (per_device or {}).items()}
    for d in data["devices"]:
        if params and d["name"] in params:
            merged.setdefault(d["name"], {})["params"] = {**d.get("params", {}), **params[d["name"]]}
    missing = set(params or {}) - {d["name"] for d in data["devices"]}
    if missing:
        raise KeyError(f"{src}: no device {', '.join(sorted(missing))}")
    return write_variant(src, tmp / name, per_device=merged)


def run_scenario(sequence: Path, bench: Path, link: Link, tmp: Path, *, faults: dict | Path | None = None,
                 params: dict[str, dict] | None = None, per_device: dict[str, dict] | None = None, seed: int = 0,
                 timeout_s: float = 60.0, during=None, sim_log: bool = False,
                 linger_s: float = 0.0, force: bool = False, sim_operator: bool = True) -> ScenarioRun:
    """Start the simulator (faults from ``faults``), run ``sequence`` with ``vsbench run`` on ``link``, wait
    for it (``timeout_s``), stop the simulator, and collect the run directory.  ``during(host, sim)`` is
    called once the host process has started (e.g. to SIGKILL it); its return value goes to ``extra``.
    ``linger_s``: keep the simulator running this long (s) after the host exits.  The run goes to
    ``tmp/run``; the host refuses one that already holds a recorded run unless ``force``.  ``sim_operator``:
    the simulator hangs the tip loads the host's operator asks for (False: the host's console operator)."""
    tmp.mkdir(parents=True, exist_ok=True)
    bench_path = make_bench(bench, tmp, params=params, per_device=per_device) if (params or per_device) else \
        write_variant(bench, tmp / "bench.toml")
    extra_args: list[str] = []
    if isinstance(faults, (str, Path)):
        extra_args += ["--faults", str(faults)]         # a TOML file with a [faults] table
    elif faults is not None:
        faults_path = tmp / "faults.toml"
        faults_path.write_text(dumps({"faults": faults}))
        extra_args += ["--faults", str(faults_path)]
    log_path = tmp / "sim-sent.blf" if sim_log else None
    if log_path is not None:
        extra_args += ["--log", str(log_path)]
    out = tmp / "run"
    extra: dict = {}
    # on a multicast group or CAN the host starts with the simulator, as a host powered up with its bench
    # (both start-ups, about 3 s each, overlap); a serial adapter is opened by the host, so it comes second
    together = link.interface != "slcan"
    host_args = ["--no-plots", "--quiet"] + (["--wait-devices", f"{READY_TIMEOUT_S:g}"] if together else []) \
        + (["--force"] if force else [])
    with ExitStack() as stack:
        load_socket = stack.enter_context(load_socket_path()) if sim_operator else None
        sim = stack.enter_context(SimProcess(bench_path, link, seed=seed, extra=extra_args, wait=not together,
                                             load_socket=load_socket))
        host = HostProcess(sequence, link, out, bench=bench_path, extra=host_args, load_socket=load_socket)
        started = time.time()
        watch = _DropWatch(sim.pid, host.pid).start()
        try:
            sim.wait_ready()
            if during is not None:
                extra["during"] = during(host, sim)
            rc = host.wait(timeout_s)
            if rc is None:
                host.stop()
                rc = None
        finally:
            host.stop()
        ended = time.time()
        time.sleep(max(0.0, ended + linger_s - time.time()))
        watch.stop()
        sim.stop()
    summary_path = out / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    try:   # the simulator's model plant fell back: the run says so, as an embedded run does
        extra["plant_report"] = mark_run(out, sim.text("stderr"), summary)
    except ValueError as exc:
        raise HarnessError(f"vsbench sim: {exc}\n{sim.tail()}") from None
    events_path = out / "events.jsonl"
    events = [json.loads(line) for line in events_path.read_text().splitlines() if line.strip()] \
        if events_path.exists() else []
    return ScenarioRun(
        rc,
        out,
        bench_path,
        summary,
        events,
        host.text("stderr"),
        host.text("stdout"),
        sim.text("stderr"),
        sim_stats(sim.text("stderr")),
        started,
        ended,
        sim.ready_wall,
        log_path,
        extra,
        watch.drops[0],
        watch.drops[1],
    )


class _DropWatch:
    """Samples the kernel drop counters of two processes' UDP sockets every 50 ms (max seen)."""

    def __init__(self, *pids: int) -> None:
        import threading

        self.pids = pids
        self.drops = [0] * len(pids)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="hil-dropwatch")

    def _run(self) -> None:
        while True:
            for i, pid in enumerate(self.pids):
                d = process_socket_drops(pid)
                if d is not None:
                    self.drops[i] = max(self.drops[i], d)
            if self._stop.wait(0.05):
                return

    def start(self) -> "_DropWatch":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
