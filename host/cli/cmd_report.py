"""``vsbench report DIR``: regenerate plots/*.png and a one-page summary (report.md) from a run directory."""
from __future__ import annotations

import argparse
import sys

from host.cli.errors import fail


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "run_dir", metavar="DIR", help="a run directory written by vsbench run, or a campaign directory"
    )
    parser.add_argument("--no-plots", action="store_true", help="only the text summary")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    if (Path(args.run_dir) / "campaign.json").is_file():    # a campaign directory (vsbench campaign)
        from host.campaign.report_cli import report_campaign
        return report_campaign(args.run_dir, plots=not args.no_plots)
    from host.rundir.report import ReportError, summary_page

    try:
        page = summary_page(args.run_dir)
    except ReportError as exc:
        return fail("report", str(exc))
    if not args.no_plots:
        from host.rundir.plots import make_plots
        make_plots(args.run_dir)
        page = summary_page(args.run_dir)
    from pathlib import Path
    (Path(args.run_dir) / "report.md").write_text(page, encoding="utf-8")
    sys.stdout.write(page)
    return 0
