"""``vsbench run SEQ --view``: the page beside a run in this process.

    view = start_run_view(runner, sim=sim, host="127.0.0.1", port=8765, speed=1.0)   # ViewStartError
    print(view.banner)                # view on http://127.0.0.1:8765/?token=...
    runner.run()
    view.close()

The shape is the embedded simulator's plant; on a real bus the run's page shows the tracker's markers only
(the model is not solved in the control process: a solve holds the interpreter for milliseconds; a second
``vsbench view --bench ... --interface ...`` process draws the model shape without touching the run).
"""
from __future__ import annotations

from host.view.publish import RunPublisher
from host.view.server import ViewServer
from host.view.snapshot import SnapshotBox
from host.view.sources import RunSource


class ViewStartError(RuntimeError):
    """The page could not be served (e.g. the port is taken); the text says why."""


class RunView:
    def __init__(self, server: ViewServer, publisher: RunPublisher) -> None:
        self.server, self.publisher = server, publisher

    @property
    def banner(self) -> str:
        return f"view on {self.server.url}"

    def close(self) -> None:
        self.server.close()


def start_run_view(runner, *, sim=None, host: str = "127.0.0.1", port: int = 0, speed: float = 1.0,
                   rate_hz: float = 20.0) -> RunView:
    box = SnapshotBox()
    publisher = RunPublisher(box, sim=sim, speed=speed, rate_hz=rate_hz)
    publisher.attach(runner)
    source = RunSource(runner.bench, runner.sequence.name, publisher, runner.mode)
    server = ViewServer(source, host=host, port=port)
    try:
        server.start()
    except OSError as exc:
        runner.view = None
        raise ViewStartError(f"cannot serve the view on {host}:{port}: {exc.strerror or exc}") from None
    return RunView(server, publisher)
