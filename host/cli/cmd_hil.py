"""``vsbench hil SEQUENCE``: one hardware-in-the-loop run, host and simulator as two real processes.

    vsbench hil examples/pam-cocontraction.toml [--bench FILE] [--interface udp_multicast|slcan|socketcan]
                [--faults FILE] [--seed N] [--out DIR] [--timeout S]

Starts ``vsbench sim`` on a fresh link (udp_multicast: a unique ff11:: group and port; slcan: a pty pair;
socketcan: vcan0), runs ``vsbench run SEQUENCE`` against it in real time, watches the bus with an
independent python-can listener (not on slcan), then prints the outcome: the run's exit and reason, the
simulator's frame counts, frames the kernel dropped on either side's socket, and what the listener heard.
The simulator plays the operator who hangs the tip loads of ``apply_load`` / ``measure_stiffness``: both
processes get ``--load-socket`` on one private Unix socket (``protocol/load_channel.py``).
Exit status: the run's (0 completed, 1 aborted), 2 on bad arguments.  The suite is ``pytest hil``.
"""
from __future__ import annotations

import argparse
import sys

from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", help="sequence file (TOML)")
    parser.add_argument("--bench", help="bench file (default: the sequence's [sequence] bench)")
    parser.add_argument("--interface", default="udp_multicast", choices=("udp_multicast", "slcan", "socketcan"),
                        help="link between the two processes (default udp_multicast)")
    parser.add_argument("--faults", help="TOML file with a [faults] table for the simulator")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed")
    parser.add_argument("--out", help="directory for the run (DIR/run) and the bench copy (default: a temp dir); "
                                      "refused if DIR/run already holds a recorded run, unless --force")
    parser.add_argument("--force", action="store_true", help="replace the recorded run in --out")
    parser.add_argument("--timeout", type=float, default=600.0, help="give up on the host after S seconds")


def run(args: argparse.Namespace) -> int:
    import tempfile
    import tomllib
    from pathlib import Path

    seq = Path(args.sequence)
    if not seq.is_file():
        return fail("hil", f"sequence file {seq} not found")
    if args.bench:
        bench = Path(args.bench)
    else:
        try:
            rel = tomllib.loads(seq.read_text())["sequence"]["bench"]
        except (tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
            return fail("hil", f"{seq}: no [sequence] bench to run against ({exc}); give --bench")
        bench = (seq.parent / rel).resolve()
    if not bench.is_file():
        return fail("hil", f"bench file {bench} not found")
    if args.faults and not Path(args.faults).is_file():
        return fail("hil", f"faults file {args.faults} not found")
    if not args.timeout > 0:
        return fail("hil", f"--timeout {args.timeout}: must be > 0")

    from host.rundir import RunDirExistsError, check_not_recorded

    if args.out:
        try:
            check_not_recorded(Path(args.out) / "run", force=args.force)
        except RunDirExistsError as exc:
            return fail("hil", str(exc))

    from hil.harness import HarnessError, open_link
    from hil.listener import Listener
    from hil.scenario import run_scenario

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="vsbench-hil-"))
    try:
        link = open_link(args.interface)
    except Exception as exc:  # pytest's Skipped for a missing vcan0, OSError for a pty
        return fail("hil", f"cannot open a {args.interface} link: {exc}")
    ear = None
    try:
        if link.listenable:
            ear = Listener(link.interface, link.host_channel, link.port)
        try:
            result = run_scenario(seq, bench, link, out, faults=Path(args.faults) if args.faults else None,
                                  seed=args.seed, timeout_s=args.timeout, force=args.force)
        except HarnessError as exc:
            print(f"vsbench hil: {exc}", file=sys.stderr)
            return 1
        heard = ear.count() if ear else None
    finally:
        if ear is not None:
            ear.close()
        link.close()
    s = result.summary
    state = "completed" if result.rc == 0 else f"ABORTED (exit {result.rc})"
    print(f"{state}: {seq.name} on {bench.name} over {args.interface}; reason: {s.get('reason', '?')}")
    print(f"  run directory: {result.out} ({s.get('frames', 0)} frames logged by the host, "
          f"malformed_frames: {s.get('malformed_frames', '?')})")
    st = result.sim_stats
    if st:
        print(f"  simulator: {st['sent']} frames sent, {st['dropped']} dropped by fault injection, "
              f"{st['malformed']} malformed received, {st['duration_s']:.1f} s")
    if "plant_fell_back" in s:       # the simulator's plant report, merged into summary.json (hil.plant_report)
        print(f"  simulator plant: {s['model_failures']} failed model solves"
              + (" - FELL BACK: this run's numbers are not all the model's" if s["plant_fell_back"] else ""))
    elif s.get("plant_report_source") == "missing":
        print("  simulator plant: no failure report (the simulator did not stop cleanly)")
    print(f"  kernel socket drops: simulator {result.sim_socket_drops}, host {result.host_socket_drops}")
    if heard is not None:
        print(f"  independent listener: {heard} frames")
    for m in s.get("metrics", {}).get("stiffness", []):     # tip loads hung by the simulator (load channel)
        bound = ", ".join(f"{k} = {v}" for k, v in (m.get("bindings") or {}).items())
        print(f"  stiffness {m.get('name')}" + (f" ({bound})" if bound else "") + f": {m['stiffness_n_per_m']:.4g} "
              f"+- {m.get('stiffness_se_n_per_m', float('nan')):.2g} N/m")
    return 0 if result.rc == 0 else (result.rc if result.rc and result.rc > 0 else 1)
