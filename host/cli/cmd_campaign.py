"""``vsbench campaign FILE``: many embedded runs of one sequence over grid axes, Monte Carlo samples and seeds,
on Dask; ``vsbench campaign --targets FILE`` lists what a campaign may vary; ``vsbench campaign fit FIT.toml``
fits model parameters to recorded runs.

    vsbench campaign FILE [--out DIR] [--workers N | --scheduler tcp://HOST:PORT] [--no-plots] [--quiet]
    vsbench campaign run FILE ...          (the same)
    vsbench campaign --targets FILE
    vsbench campaign fit FIT.toml [--out DIR] [--workers N | --scheduler tcp://HOST:PORT]

Results go to DIR (default campaigns/<name>; fits/<name> for a fit): campaign.json, runs/<key>/,
results.parquet, results.csv, plots/.  The same command again skips every completed run.  Exit status: 0
every run completed, 1 some run aborted, fell back or was lost (its row says which), 2 bad input (nothing
ran), 130 interrupted (finished runs kept).
"""
from __future__ import annotations

import argparse
import re
import sys

from host.cli.errors import fail

_SCHEDULER = re.compile(r"^tcp://[A-Za-z0-9_.\-\[\]:]+:\d{1,5}$")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("words", nargs="*", metavar="[run|fit] FILE",
                        help="a campaign file (TOML), or 'fit' and a fit file")
    parser.add_argument("--targets", action="store_true",
                        help="list every target of the campaign's bench, sequence, preset and faults, and exit")
    parser.add_argument("--out", help="output directory (default: campaigns/<name>, fits/<name>)")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: the cores of this machine)")
    parser.add_argument("--scheduler", help="an existing Dask scheduler, tcp://HOST:PORT (default: a LocalCluster "
                                            "on 127.0.0.1)")
    parser.add_argument("--no-plots", action="store_true", help="no plots (neither per run nor of the campaign)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    words = list(args.words)
    mode = "run"
    if words and words[0] in ("run", "fit"):
        mode = words.pop(0)
    if len(words) != 1:
        return fail("campaign", f"expected one {'fit' if mode == 'fit' else 'campaign'} file, got {len(words)}: "
                                f"{' '.join(words) or '(none)'}")
    if args.workers is not None and not 1 <= args.workers <= 512:
        return fail("campaign", f"--workers {args.workers}: must be in 1..512")
    if args.scheduler and args.workers is not None:
        return fail("campaign", "--workers starts a local cluster; with --scheduler the cluster's own workers run")
    if args.scheduler and not _SCHEDULER.match(args.scheduler):
        return fail("campaign", f"--scheduler {args.scheduler!r}: expected tcp://HOST:PORT")
    if mode == "fit":
        if args.targets:
            return fail("campaign", "--targets lists a campaign file's targets; not with fit")
        from host.campaign.fit_cli import run_fit
        return run_fit(words[0], args)
    return _run_campaign(words[0], args)


def _run_campaign(path: str, args) -> int:
    from pathlib import Path

    from host.campaign.spec import load_campaign
    from protocol.tomlfile import FileError

    try:
        camp = load_campaign(path)
    except FileError as exc:
        return fail("campaign", str(exc))
    if args.targets:
        print(f"# targets of campaign {camp.name}: bench {camp.bench_path}, sequence {camp.sequence_path}"
              + (f", preset {camp.catalog.preset_base[1]}" if camp.catalog.preset_base else ", no model preset"))
        sys.stdout.write("\n".join(camp.catalog.lines()) + "\n")
        return 0
    from host.campaign.execute import CampaignDirError, execute

    out = Path(args.out) if args.out else Path("campaigns") / camp.name
    try:
        outcome = execute(camp, out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet,
                          plots=not args.no_plots)
    except CampaignDirError as exc:
        return fail("campaign", str(exc))
    except OSError as exc:     # e.g. a scheduler that does not answer
        return fail("campaign", f"cannot run the campaign: {exc}")
    if not args.no_plots and outcome.rows:
        from host.campaign.plots import make_campaign_plots
        try:
            make_campaign_plots(out, camp.spec_dict())
        except Exception as exc:  # noqa: BLE001 - plots are a convenience; the table is on disk
            print(f"vsbench campaign: warning: plots failed: {exc}", file=sys.stderr)
    counts: dict[str, int] = {}
    for r in outcome.rows:
        counts[r.get("status", "?")] = counts.get(r.get("status", "?"), 0) + 1
    print(f"campaign {camp.name}: {len(outcome.rows)} runs ({outcome.ran} run now, {outcome.skipped} already complete) "
          f"in {outcome.wall_s:.1f} s: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())) + f" -> {out}")
    return 0 if outcome.failed == 0 else 1
