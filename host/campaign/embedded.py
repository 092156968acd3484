"""One embedded run (the bench's simulator in-process on a simulated clock, opened as ``vsbench run`` without
``--interface`` opens it) of a loaded bench and sequence into a run directory, callable from any thread (no
signal handlers, no progress bar): what a campaign worker executes."""
from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from pathlib import Path

_channels = itertools.count()


@dataclass
class EmbeddedResult:
    result: object                 # host.run.RunResult
    plant_model_failures: int      # solves where the plant fell back to its stand-in or held the last state
    plant_last_error: str


def run_embedded(sequence, bench, out: str | Path, *, seed: int = 0, plots: bool = True) -> EmbeddedResult:
    """Run ``sequence`` on ``bench``'s simulator into ``out`` (a new directory; refused if it holds a run): the
    simulator and its link as ``vsbench run`` opens them (``host.cli.cmd_run.open_embedded``)."""
    from host.cli.cmd_run import open_embedded
    from host.node import HostNode
    from host.run import Runner, SimOperator
    from host.rundir import RunDir

    sim, sim_bus, host_bus, clock = open_embedded(bench, f"vsbench-campaign-{os.getpid()}-{next(_channels)}",
                                                  seed=seed)
    try:
        rundir = RunDir(out)
        node = HostNode(bench, host_bus, clock, rundir.frames, tick=sim.step_until)
    except BaseException:
        sim_bus.shutdown()
        host_bus.shutdown()
        raise
    try:
        runner = Runner(bench, sequence, node, rundir, SimOperator(sim), mode="embedded")
        if hasattr(sim.plant, "failure_report"):
            runner.plant_report = sim.plant.failure_report      # summary.json model_failures, as vsbench run
        result = runner.run()
    finally:
        node.close()          # shuts the host's end
        sim_bus.shutdown()
    if plots:
        from host.rundir.plots import make_plots
        make_plots(rundir.path)
    plant = sim.plant
    return EmbeddedResult(result, int(getattr(plant, "model_failures", 0)), str(getattr(plant, "last_model_error", "")))
