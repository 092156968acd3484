"""The operator played by a simulator process (HIL): tip loads go over the load channel to ``vsbench sim``.

    operator = SimulatorProcessOperator("/tmp/vsb-op-x/load.sock", clock)   # vsbench sim --load-socket PATH
    done = operator.apply_load([0.0, 0.0, 9.81])      # the runner polls done() every control cycle

In embedded mode ``SimOperator`` sets the load on the in-process plant.  On a real bench
``ConsoleOperator`` asks a person.  When the bench is a simulator in another process, this operator
sends the load as one request line (``protocol.load_channel``).  The simulator sets it on its plant
and acknowledges it.  ``done()`` turns true on the ack that echoes the request's id and force.

The exchange runs on a helper thread, so the control loop keeps the bus alive meanwhile.  The thread's
socket operations time out after ``timeout_s``.  ``done()`` checks the same bound on the injected clock
and raises :class:`~host.run.runner.RunAborted` with a clear reason when the channel is missing, the
simulator refuses the load, or no ack comes in time.  The runner then stops the bench safely.
"""
from __future__ import annotations

import socket
import threading
from dataclasses import dataclass, field

from protocol.load_channel import MAX_LINE_BYTES, LoadChannelError, decode_reply, encode_request

# Assumption: the simulator answers within a few ms (it only stores the force); 5 s covers a simulator
# process stalled by a loaded machine and still stops a run whose load never arrives.
LOAD_ACK_TIMEOUT_S = 5.0


@dataclass
class _Exchange:
    request_id: int
    force_n: list[float]
    deadline: float
    ack: dict | None = None
    error: str | None = None
    recorded: bool = False
    finished: threading.Event = field(default_factory=threading.Event)


class SimulatorProcessOperator:
    """Hangs tip loads by asking the simulator process on the load socket at ``path``; ``acks`` lists the
    acknowledged ``(force_n, simulator time s)``."""

    def __init__(self, path: str, clock, timeout_s: float = LOAD_ACK_TIMEOUT_S) -> None:
        if not timeout_s > 0:
            raise ValueError(f"SimulatorProcessOperator: timeout_s {timeout_s} must be > 0")
        self.path, self.clock, self.timeout_s = str(path), clock, float(timeout_s)
        self.load_n = [0.0, 0.0, 0.0]
        self.acks: list[tuple[list[float], float]] = []
        self._next_id = 0

    def apply_load(self, force_n, prompt: str | None = None):
        force = [float(v) for v in force_n]
        self._next_id += 1
        ex = _Exchange(self._next_id, force, self.clock.now() + self.timeout_s)
        threading.Thread(target=self._exchange, args=(ex,), daemon=True, name="load-request").start()

        def done() -> bool:
            if not ex.finished.is_set():
                if self.clock.now() <= ex.deadline:
                    return False
                self._fail(ex, f"no acknowledgement within {self.timeout_s:g} s")
            if ex.error is not None:
                self._fail(ex, ex.error)
            if not ex.recorded:
                ex.recorded = True
                self.load_n = force
                self.acks.append((force, ex.ack["t_s"]))
            return True

        return done

    def confirm(self, prompt: str):
        """The simulator has nothing to confirm (as ``SimOperator``): done at once."""
        return lambda: True

    def _fail(self, ex: _Exchange, why: str):
        from host.run.runner import RunAborted

        raise RunAborted(f"tip load {ex.force_n} N via the simulator's load channel {self.path}: {why}")

    def _exchange(self, ex: _Exchange) -> None:
        """Send one request and read its reply (helper thread; every socket operation bounded)."""
        try:
            ex.ack = self._ask(ex)
        except (FileNotFoundError, ConnectionRefusedError):
            ex.error = f"no load channel at {self.path} (is vsbench sim running with --load-socket {self.path}?)"
        except TimeoutError:
            ex.error = f"no reply within {self.timeout_s:g} s"
        except (OSError, LoadChannelError) as exc:
            ex.error = str(exc)
        finally:
            ex.finished.set()

    def _ask(self, ex: _Exchange) -> dict:
        line = encode_request(ex.request_id, ex.force_n)
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
            sock.settimeout(self.timeout_s)
            sock.connect(self.path)
            sock.sendall(line)
            buf = b""
            while b"\n" not in buf:
                chunk = sock.recv(MAX_LINE_BYTES)
                if not chunk:
                    raise LoadChannelError("the simulator closed the load channel without a reply")
                buf += chunk
                if len(buf) > MAX_LINE_BYTES:
                    raise LoadChannelError(f"load reply longer than {MAX_LINE_BYTES} bytes")
        reply = decode_reply(buf.split(b"\n", 1)[0])
        if reply["op"] == "error":
            raise LoadChannelError(f"the simulator refused it: {reply['error']}")
        if reply["id"] != ex.request_id or reply["force_n"] != ex.force_n:
            raise LoadChannelError(f"ack for request {reply['id']} with force {reply['force_n']} N does not match "
                                   f"request {ex.request_id} ({ex.force_n} N)")
        return reply
