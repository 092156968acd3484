"""``vsbench report DIR`` for a campaign directory: its plots regenerated and report.md written and shown."""
from __future__ import annotations

import sys
from pathlib import Path


def report_campaign(out: str, plots: bool = True) -> int:
    from host.campaign.report import CampaignReportError, campaign_page

    try:
        page = campaign_page(out)
    except CampaignReportError as exc:
        print(f"vsbench report: error: {exc}", file=sys.stderr)
        return 2
    if plots:
        import json

        from host.campaign.plots import make_campaign_plots
        spec = json.loads((Path(out) / "campaign.json").read_text(encoding="utf-8")).get("spec", {})
        make_campaign_plots(out, spec)
        page = campaign_page(out)
    (Path(out) / "report.md").write_text(page, encoding="utf-8")
    sys.stdout.write(page)
    return 0
