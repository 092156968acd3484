"""The one error every model raises for bad input.

``InputError`` is raised by every statics model (and its inverse, calibration and presets) when an input
is wrong before any numerics run: a wrong count, a non-finite value, a value outside what the robot can
take (a negative tendon tension, a pressure above the rated one), inconsistent displacements.  Finite
input that is merely extreme is never an error: the solver reports it as ``converged = False`` with a
message saying why.  It subclasses ``ValueError`` so that callers written against ``ValueError`` keep
working.
"""
from __future__ import annotations


class InputError(ValueError):
    """An input a model cannot take; the message names the input and the allowed values."""
