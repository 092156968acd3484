"""A simulated NDI Aurora on a pseudo-terminal: the subset of NDI's serial API that scikit-surgerynditracker
(through ndicapi) speaks to an Aurora, so the host's real serial path can be pointed at it.

    aurora = AuroraEmulator(poses)        # poses() -> [(q (qw, qx, qy, qz), position mm) or None, ...]
    aurora.path                           # "/dev/pts/N": the serial_port of a bench's ndi tracker
    aurora.close()

The wire (NDI API, ASCII): a command is ``NAME:args`` followed by its CRC16 as 4 hex digits and CR; every
reply is text, its CRC16 (4 hex) and CR.  CRC16 is NDI's polynomial x^16 + x^15 + x^2 + 1 (reflected 0xA001,
initial 0: CRC-16/ARC).  Answered: INIT, COMM (the line's speed is the pty's, so only acknowledged), VER
(firmware "AURORA Rev 007": the library then asks TX, not the binary BX), GETINFO (ERROR01: unsupported, as on
an older Aurora), PHSR (00/01 all tools, 02 not initialised, 03 not enabled), PINIT, PENA, TSTART, TSTOP and
TX: per enabled tool its port handle, the transform (q0 qx qy qz as sign + 5 digits x 1e-4, x y z as sign
+ 6 digits x 0.01 mm, RMS error as sign + 5 digits x 1e-4) or MISSING, port status and frame number (8 hex
each), LF; then the system status (4 hex).  Anything else: ERROR01.  Wired tools sit on handles 0A, 0B, ...
The frame counter runs at ``rate_hz`` (an Aurora measures at 40 Hz).
"""
from __future__ import annotations

import os
import select
import termios
import threading
import time
import tty

FIRMWARE = "AURORA Rev 007"
RATE_HZ = 40.0            # the Aurora's measurement rate


def crc16(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def _signed(value: float, digits: int) -> str:
    n = round(value)
    limit = 10 ** digits - 1
    n = max(-limit, min(limit, n))
    return ("+" if n >= 0 else "-") + f"{abs(n):0{digits}d}"


def transform_text(q, position_mm, error: float = 0.0) -> str:
    """The 51 characters of one tool's transform in a TX reply."""
    return ("".join(_signed(v * 1e4, 5) for v in q) + "".join(_signed(v * 100.0, 6) for v in position_mm)
            + _signed(error * 1e4, 5))


class AuroraEmulator:
    def __init__(self, poses, rate_hz: float = RATE_HZ) -> None:
        self.poses = poses
        self.rate_hz = rate_hz
        self.master, self._slave = os.openpty()
        for fd in (self.master, self._slave):
            tty.setraw(fd, termios.TCSANOW)
        self.path = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self.handles = [0x0A + i for i in range(len(poses()))]
        self.initialised: set[int] = set()
        self.enabled: set[int] = set()
        self.tracking = False
        self.t0 = time.monotonic()
        self.commands: list[str] = []
        self.bad_crc = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="aurora-emulator", daemon=True)
        self._thread.start()

    # -- the line ----------------------------------------------------------------------------------
    def _serve(self) -> None:
        buffer = b""
        while not self._stop.is_set():
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if not ready:
                continue
            try:
                chunk = os.read(self.master, 4096)
            except (BlockingIOError, OSError):
                continue
            buffer += chunk
            while b"\r" in buffer:
                line, buffer = buffer.split(b"\r", 1)
                reply = self.answer(line.decode("ascii", "replace"))
                if reply is not None:
                    self._write(reply.encode("ascii") + f"{crc16(reply.encode('ascii')):04X}\r".encode("ascii"))

    def _write(self, data: bytes) -> None:
        while data and not self._stop.is_set():
            try:
                n = os.write(self.master, data)
                data = data[n:]
            except BlockingIOError:
                time.sleep(0.001)

    # -- commands ----------------------------------------------------------------------------------
    def answer(self, line: str) -> str | None:
        if not line:
            return None
        name, _, rest = line.partition(":")
        if _ and len(rest) >= 4:                            # NAME:args + CRC of "NAME:args"
            args, crc = rest[:-4], rest[-4:]
            if crc.upper() != f"{crc16((name + ':' + args).encode('ascii')):04X}":
                self.bad_crc += 1
                return "ERROR04"                             # NDI: bad CRC
        else:
            args = rest
        self.commands.append(name)
        if name in ("INIT", "COMM", "TSTOP"):
            self.tracking = self.tracking and name != "TSTOP"
            return "OKAY"
        if name == "TSTART":
            self.tracking = True
            return "OKAY"
        if name == "VER":
            return f"NDI Aurora (simulated)\nFreeze Tag: {FIRMWARE}\nCharacteristic:0001\n"
        if name == "PHSR":
            which = args[:2] or "00"
            if which == "02":
                pick = [h for h in self.handles if h not in self.initialised]
            elif which == "03":
                pick = [h for h in self.handles if h in self.initialised and h not in self.enabled]
            else:
                pick = list(self.handles)
            return f"{len(pick):02X}" + "".join(f"{h:02X}001" for h in pick)
        if name in ("PINIT", "PENA"):
            handle = int(args[:2] or "0", 16)
            if handle not in self.handles:
                return "ERROR0A"                             # NDI: invalid port handle
            (self.initialised if name == "PINIT" else self.enabled).add(handle)
            return "OKAY"
        if name == "TX":
            if not self.tracking:
                return "ERROR0C"                             # NDI: not in tracking mode
            return self._tx()
        return "ERROR01"                                     # NDI: invalid command

    def _tx(self) -> str:
        frame = int((time.monotonic() - self.t0) * self.rate_hz) & 0xFFFFFFFF
        poses = self.poses()
        out = [f"{len(self.enabled):02X}"]
        for i, h in enumerate(self.handles):
            if h not in self.enabled:
                continue
            pose = poses[i] if i < len(poses) else None
            body = "MISSING" if pose is None else transform_text(pose[0], pose[1])
            status = 0x00000031 if pose is not None else 0x00000011      # tool in port, initialised, enabled
            out.append(f"{h:02X}{body}{status:08X}{frame:08X}\n")
        out.append("0000")
        return "".join(out)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


def main(argv=None) -> int:
    """``python -m firmware_sim.ndi_aurora --tool QW,QX,QY,QZ,X_MM,Y_MM,Z_MM [--tool ...|--missing-tool]``:
    an Aurora with fixed tools in its own process (ndicapi holds the GIL while it waits on the line, so the
    emulator cannot share a process with the library).  Prints ``aurora: ready PATH`` and serves until
    stdin closes or SIGTERM."""
    import argparse
    import signal
    import sys

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--tool", action="append", default=[], help="qw,qx,qy,qz,x_mm,y_mm,z_mm of one tool")
    ap.add_argument("--missing-tool", action="count", default=0, help="a tool the field generator cannot see")
    args = ap.parse_args(argv)
    poses: list = []
    for text in args.tool:
        v = [float(x) for x in text.split(",")]
        if len(v) != 7:
            ap.error(f"--tool {text}: expected 7 numbers")
        poses.append((tuple(v[:4]), tuple(v[4:])))
    poses += [None] * args.missing_tool
    aurora = AuroraEmulator(lambda: poses)
    signal.signal(signal.SIGTERM, lambda *_: aurora._stop.set())
    print(f"aurora: ready {aurora.path}", flush=True)
    try:
        threading.Thread(target=lambda: (sys.stdin.read(), aurora._stop.set()), daemon=True).start()
        while not aurora._stop.wait(0.1):
            pass
    finally:
        aurora.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
