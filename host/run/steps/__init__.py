"""The built-in step types, one module per family, registered in ``host.sequence.registry`` in the order
``vsbench run --steps`` and the validator's messages list them.

A step type declares its fields (a frozen ``StepFields`` dataclass), its cross-checks against the bench
(``check``) and how it runs (``run``: a generator over a ``context.StepContext``, one ``yield`` per control
cycle).  Adding one: a class in the module of its family (or a new module here), one line below.
"""
from host.run.steps.context import StepContext
from host.run.steps.control_flow import Repeat, Sweep
from host.run.steps.erem import SetLengths
from host.run.steps.load import ApplyLoad, AwaitLoad, Hold, WaitUntil
from host.run.steps.measure import MeasurePose, MeasureStiffness
from host.run.steps.motion import Move
from host.run.steps.pneumatic import SetPressures
from host.run.steps.stiffen import Release, StiffenEremLock, StiffenPam, StiffenSma
from host.run.steps.tension import SetTensions, Tare
from host.run.steps.tracking import RegisterTracker, TrackTip
from host.sequence.registry import register

BUILTIN = (Move, Tare, SetTensions, SetLengths, SetPressures, StiffenSma, StiffenEremLock, StiffenPam, Release,
           ApplyLoad, AwaitLoad, Hold, MeasureStiffness, MeasurePose, TrackTip, WaitUntil, RegisterTracker,
           Sweep, Repeat)
for _step_type in BUILTIN:
    register(_step_type)

__all__ = ["BUILTIN", "StepContext"]
