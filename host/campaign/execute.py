"""Run a campaign's points on Dask: a LocalCluster on this machine (worker processes, scheduler and
dashboards on 127.0.0.1 only) or an existing scheduler, skipping every key already complete in DIR/runs/.

Each point is one task (``host.campaign.worker.run_point``) named after its key; the client collects rows
as tasks finish and rewrites DIR/results.parquet and results.csv (at most every ``write_every_s`` and at
the end).  A worker that dies mid-run: the scheduler re-runs its task elsewhere (Dask's own rescheduling,
up to ``distributed.scheduler.allowed-failures``); a task that raised is retried ``retries`` times.  A
client killed or stopped (Ctrl-C): the finished runs are in DIR/runs/ already; the same command again
runs only the rest.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

from host.campaign.results import write_tables
from host.campaign.worker import completed_row

LOOPBACK = "127.0.0.1"


class CampaignDirError(ValueError):
    """An output directory that holds something other than this campaign's runs."""


@dataclass
class Outcome:
    rows: list
    ran: int            # runs executed now
    skipped: int        # runs found complete
    failed: int         # rows whose status is not completed
    lost: int           # runs whose task could not finish (their keys run again next time)
    wall_s: float


def check_out_dir(out: Path, name: str) -> None:
    """Refuse an --out that is a recorded run, another campaign's directory or a non-empty foreign directory."""
    from host.rundir import recorded_files

    if out.exists() and not out.is_dir():
        raise CampaignDirError(f"{out}: exists and is not a directory")
    if recorded_files(out):
        raise CampaignDirError(f"{out}: holds a recorded run ({', '.join(recorded_files(out))}), not a campaign")
    meta = out / "campaign.json"
    if meta.exists():
        try:
            other = json.loads(meta.read_text(encoding="utf-8")).get("spec", {}).get("name")
        except json.JSONDecodeError:
            other = None
        if other != name:
            raise CampaignDirError(f"{out}: holds campaign {other!r}, not {name!r}; choose another --out")
    elif out.is_dir() and any(p for p in out.iterdir() if p.name not in ("runs", "incomplete", "plots")):
        raise CampaignDirError(f"{out}: not empty and not a campaign directory; choose another --out")


def write_campaign_json(out: Path, camp) -> None:
    doc = {"spec": camp.spec_dict(),
           "runs": [{"index": p.index, "key": p.key, "axes": p.axes, "sample": p.sample, "seed": p.seed,
                     "preset": p.preset} for p in camp.points]}
    tmp = out / "campaign.json.tmp"
    tmp.write_text(json.dumps(doc, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, out / "campaign.json")


def local_cluster(workers: int):
    """A LocalCluster of ``workers`` single-threaded worker processes, everything bound to 127.0.0.1."""
    import logging

    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host=LOOPBACK,
                        dashboard_address=f"{LOOPBACK}:0", worker_dashboard_address=f"{LOOPBACK}:0",
                        silence_logs=logging.ERROR)


def execute(camp, out: str | Path, *, workers: int | None = None, scheduler: str | None = None, client=None,
            progress: bool = True, plots: bool = True, retries: int = 2, write_every_s: float = 2.0) -> Outcome:
    """Run every point of ``camp`` not yet complete in ``out``; return the rows of all of them."""
    out = Path(out)
    check_out_dir(out, camp.name)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    write_campaign_json(out, camp)
    axes = [a.target for a in (*camp.vary, *camp.sample)]
    t0 = time.monotonic()
    rows: dict[str, dict] = {}
    todo = []
    for p in camp.points:
        row = completed_row(out, p.key)
        if row is not None:
            rows[p.key] = {**row, "index": p.index}
        else:
            todo.append(p)
    skipped = len(rows)
    lost = 0
    bar = _Progress(len(camp.points), skipped, enabled=progress)
    bar.failed = sum(1 for r in rows.values() if r.get("status") != "completed")
    last_write = 0.0
    try:
        if todo:
            own_cluster = None
            if client is None:
                from distributed import Client
                if scheduler:
                    client = Client(scheduler, timeout="30s")
                else:
                    own_cluster = local_cluster(workers or os.cpu_count() or 1)
                    client = Client(own_cluster)
                own_client = client
            else:
                own_client = None
            try:
                lost = _run(client, todo, out, camp, rows, bar, axes, retries, plots, write_every_s, last_write)
            finally:
                if own_client is not None:
                    own_client.close()
                if own_cluster is not None:
                    own_cluster.close()
    finally:
        bar.close()
        if rows:
            write_tables(out, list(rows.values()), axes)
    ordered = sorted(rows.values(), key=lambda r: r["index"])
    failed = sum(1 for r in ordered if r.get("status") != "completed")
    return Outcome(ordered, len(todo) - lost, skipped, failed, lost, time.monotonic() - t0)


def _run(client, todo, out: Path, camp, rows: dict, bar, axes, retries: int, plots: bool, write_every_s: float,
         last_write: float) -> int:
    from distributed import as_completed

    from host.campaign.worker import run_point

    metrics = list(camp.metrics) if camp.metrics else None
    futures = {}
    for p in todo:
        f = client.submit(run_point, p.payload(), str(out.resolve()), metrics, plots, key=f"vsbench-run-{p.key}",
                          pure=False, retries=retries)
        futures[f] = p
    lost = 0
    for fut in as_completed(list(futures)):
        p = futures[fut]
        try:
            row = fut.result()
        except Exception as exc:  # noqa: BLE001 - KilledWorker after too many deaths, or a failure past its retries
            lost += 1
            rows[p.key] = {"index": p.index, "key": p.key, "seed": p.seed, "sample": p.sample, **p.axes,
                           "status": "lost", "reason": f"{type(exc).__name__}: {exc}"}
            bar.advance(failed=True)
            continue
        row = {**row, "index": p.index}
        rows[p.key] = row
        bar.advance(failed=row.get("status") != "completed")
        now = time.monotonic()
        if now - last_write >= write_every_s:
            write_tables(out, list(rows.values()), axes)
            last_write = now
    return lost


class _Progress:
    """A rich progress bar: runs done of total, failed, rate (runs/min) and time left; off when not a TTY."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        import sys

        self.total, self.done, self.failed, self.new = total, done, 0, 0
        self.t0 = time.monotonic()
        self.enabled = enabled and sys.stderr.isatty()
        self._bar = None
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(TextColumn("[bold]campaign"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("failed {task.fields[failed]}"), TextColumn("{task.fields[rate]} runs/min"),
                                 TimeRemainingColumn(), console=Console(stderr=True), transient=False)
            self._bar.start()
            self._task = self._bar.add_task("campaign", total=total, completed=done, failed=0, rate="-")

    def rate_per_min(self) -> float:
        dt = time.monotonic() - self.t0
        return 60.0 * self.new / dt if dt > 0 and self.new else math.nan

    def advance(self, failed: bool) -> None:
        self.done += 1
        self.new += 1
        self.failed += int(failed)
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, failed=self.failed, rate=f"{self.rate_per_min():.1f}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
