"""The operator's load channel: the wire format (protocol.load_channel), the simulator's server
(firmware_sim.load_channel) and the host's operator that uses it (host.run.remote_operator), over a real Unix
socket.  The plant is a recorder, so what the simulator would apply is seen independently of the ack."""
from __future__ import annotations

import io
import json
import socket
import threading

import numpy as np
import pytest

from firmware_sim.load_channel import LoadChannelServer
from host.run.remote_operator import SimulatorProcessOperator
from host.run.runner import RunAborted
from protocol.clock import SimClock
from protocol.load_channel import (
    SOCKET_PATH_MAX_BYTES,
    LoadChannelError,
    check_socket_path,
    decode_reply,
    decode_request,
    encode_ack,
    encode_request,
)

pytestmark = pytest.mark.realtime     # real sockets and helper threads


class RecordingPlant:
    """Stands in for a firmware_sim plant: records every tip load set on it (and refuses a non-finite one,
    as Plant.set_external_load does)."""

    def __init__(self) -> None:
        self.loads: list[list[float]] = []

    def set_external_load(self, force_n) -> None:
        f = np.asarray(force_n, float).reshape(3)
        if not np.all(np.isfinite(f)):
            raise ValueError("set_external_load: force must be finite")
        self.loads.append([float(v) for v in f])


@pytest.fixture
def sock_dir(tmp_path_factory):
    import tempfile
    from pathlib import Path

    d = Path(tempfile.mkdtemp(prefix="vsb-t-"))
    yield d
    for p in d.iterdir():
        p.unlink()
    d.rmdir()


def wait_done(done, limit_s: float = 5.0) -> bool:
    """Poll ``done()`` as the runner does each cycle, for at most ``limit_s`` of wall time."""
    gate = threading.Event()
    for _ in range(int(limit_s / 0.01)):
        if done():
            return True
        gate.wait(0.01)
    return False


def test_request_and_ack_lines_round_trip():
    rid, force = decode_request(encode_request(7, (0, 0.5, -9.81)))
    assert (rid, force) == (7, [0.0, 0.5, -9.81])
    assert decode_reply(encode_ack(7, force, 1.25)) == {"op": "ack", "id": 7, "force_n": force, "t_s": 1.25}


@pytest.mark.parametrize("line,what", [
    (b"not json", "not a JSON line"),
    (b"[1, 2]", "expected a JSON object"),
    (b'{"op": "unload", "id": 1, "force_n": [0, 0, 1]}', "op must be"),
    (b'{"op": "load", "id": -1, "force_n": [0, 0, 1]}', "id must be"),
    (b'{"op": "load", "id": 1, "force_n": [0, 1]}', "list of 3"),
    (b'{"op": "load", "id": 1, "force_n": [0, true, 1]}', "force_n[1] must be a number"),
    (b'{"op": "load", "id": 1, "force_n": [0, 0, NaN]}', "force_n[2] must be finite"),
    (b'{"op": "load", "id": 1, "force_n": [0, 0, 5000]}', "exceeds"),
])
def test_bad_request_lines_are_refused_naming_what(line, what):
    with pytest.raises(LoadChannelError, match=what.replace("[", r"\[").replace("]", r"\]")):
        decode_request(line)


def test_socket_path_too_long_for_af_unix_is_refused(tmp_path):
    with pytest.raises(LoadChannelError, match="at most"):
        check_socket_path(tmp_path / ("x" * (SOCKET_PATH_MAX_BYTES + 1)))
    with pytest.raises(LoadChannelError, match="does not exist"):
        check_socket_path(tmp_path / "no-such-dir" / "load.sock")


def test_operator_load_reaches_the_plant_and_done_turns_true_on_the_ack(sock_dir):
    plant, clock, log = RecordingPlant(), SimClock(10.0), io.StringIO()
    with LoadChannelServer(plant, sock_dir / "load.sock", now=lambda: 42.5, log=log) as server:
        op = SimulatorProcessOperator(server.path, clock)
        done = op.apply_load([0.0, 0.0, 9.81])
        assert wait_done(done)
        assert plant.loads == [[0.0, 0.0, 9.81]]
        assert op.load_n == [0.0, 0.0, 9.81] and op.acks == [([0.0, 0.0, 9.81], 42.5)]
        assert wait_done(op.apply_load([0, 0, 0]))
        assert plant.loads[-1] == [0.0, 0.0, 0.0] and op.load_n == [0.0, 0.0, 0.0]
        assert [f for _, f in server.applied] == plant.loads
    assert log.getvalue().splitlines() == ["load channel: tip load [0.0, 0.0, 9.81] N set at t = 42.500 s (request 1)",
                                           "load channel: tip load [0.0, 0.0, 0.0] N set at t = 42.500 s (request 2)"]
    assert not (sock_dir / "load.sock").exists()         # the server removes its socket


def test_server_answers_bad_lines_with_an_error_and_applies_nothing(sock_dir):
    plant = RecordingPlant()
    with LoadChannelServer(plant, sock_dir / "load.sock") as server:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(5.0)
            s.connect(str(server.path))
            s.sendall(b'{"op": "load", "id": 4, "force_n": [0, 0, "heavy"]}\n' + encode_request(5, [1, 0, 0]))
            buf = b""
            while buf.count(b"\n") < 2:
                chunk = s.recv(4096)
                assert chunk, "server closed early"
                buf += chunk
        first, second = (json.loads(x) for x in buf.splitlines()[:2])
        assert first["op"] == "error" and first["id"] == 4 and "force_n[2]" in first["error"]
        assert second["op"] == "ack" and second["id"] == 5
        assert plant.loads == [[1.0, 0.0, 0.0]] and server.errors == 1


def test_no_channel_at_the_path_aborts_with_a_clear_reason(sock_dir):
    op = SimulatorProcessOperator(str(sock_dir / "absent.sock"), SimClock())
    done = op.apply_load([0, 0, 1.0])
    with pytest.raises(RunAborted, match="no load channel at .*absent.sock"):
        wait_done(done)
    assert op.load_n == [0.0, 0.0, 0.0]


def test_a_load_the_channel_refuses_aborts_and_nothing_is_applied(sock_dir):
    plant = RecordingPlant()
    with LoadChannelServer(plant, sock_dir / "load.sock") as server:
        done = SimulatorProcessOperator(server.path, SimClock()).apply_load([0, 0, 2000.0])
        with pytest.raises(RunAborted, match="exceeds 1000 N"):
            wait_done(done)
    assert plant.loads == []


def silent_listener(path):
    """A socket that accepts connections and never answers (a simulator that drops the ack)."""
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(path))
    s.listen(4)
    return s


def test_no_ack_within_the_timeout_aborts_on_the_injected_clock(sock_dir):
    clock = SimClock()
    with silent_listener(sock_dir / "mute.sock"):
        op = SimulatorProcessOperator(str(sock_dir / "mute.sock"), clock, timeout_s=30.0)
        done = op.apply_load([0, 0, 1.0])
        assert not done()
        clock.advance(29.0)
        assert not done()
        clock.advance(1.5)
        with pytest.raises(RunAborted, match="no acknowledgement within 30 s"):
            done()


def test_no_reply_within_the_socket_timeout_aborts(sock_dir):
    with silent_listener(sock_dir / "mute.sock"):
        done = SimulatorProcessOperator(str(sock_dir / "mute.sock"), SimClock(), timeout_s=0.3).apply_load([0, 0, 1])
        with pytest.raises(RunAborted, match="no reply within 0.3 s"):
            wait_done(done)


def test_an_ack_that_does_not_echo_the_request_is_refused(sock_dir):
    path = sock_dir / "liar.sock"
    srv = silent_listener(path)

    def lie() -> None:
        conn, _ = srv.accept()
        with conn:
            conn.recv(4096)
            conn.sendall(encode_ack(1, [0.0, 0.0, 2.0], 0.0))      # the right id, another force

    t = threading.Thread(target=lie, daemon=True)
    t.start()
    with srv:
        done = SimulatorProcessOperator(str(path), SimClock()).apply_load([0, 0, 1.0])
        with pytest.raises(RunAborted, match="does not match"):
            wait_done(done)
    t.join(2.0)


def test_server_never_replaces_a_file_or_a_live_socket_but_reclaims_a_dead_one(sock_dir):
    data = sock_dir / "data.sock"
    data.write_text("recorded")
    with pytest.raises(LoadChannelError, match="is not a socket"):
        LoadChannelServer(RecordingPlant(), data)
    assert data.read_text() == "recorded"
    data.unlink()
    with LoadChannelServer(RecordingPlant(), sock_dir / "live.sock"):
        with pytest.raises(LoadChannelError, match="served by another process"):
            LoadChannelServer(RecordingPlant(), sock_dir / "live.sock")
    dead = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    dead.bind(str(sock_dir / "dead.sock"))
    dead.close()                                   # the file stays, nobody listens: a killed simulator's
    with LoadChannelServer(RecordingPlant(), sock_dir / "dead.sock") as server:
        assert wait_done(SimulatorProcessOperator(server.path, SimClock()).apply_load([0, 0, 1.0]))


def test_cli_load_socket_needs_a_bus_and_a_usable_path(capsys, tmp_path):
    from host.cli.main import main

    seq = "examples/pam-cocontraction.toml"
    assert main(["run", seq, "--load-socket", "/tmp/x.sock", "--out", str(tmp_path / "a")]) == 2
    assert "--load-socket needs --interface" in capsys.readouterr().err
    assert main(["run", seq, "--interface", "virtual", "--channel", "c", "--out", str(tmp_path / "b"),
                 "--load-socket", str(tmp_path / "missing" / "x.sock")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_sim_cli_refuses_a_load_socket_path_it_cannot_serve(capsys, tmp_path):
    import uuid

    from host.cli.main import main

    data = tmp_path / "run.sock"
    data.write_text("recorded data")
    assert main(["sim", "--bench", "tests/view/small-bench.toml", "--interface", "virtual", "--channel",
                 f"vsb-{uuid.uuid4().hex[:8]}", "--duration", "1", "--load-socket", str(data)]) == 2
    assert "is not a socket; refusing to replace it" in capsys.readouterr().err
    assert data.read_text() == "recorded data"
