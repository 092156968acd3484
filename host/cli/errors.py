"""The CLI's one error path for bad input: ``vsbench <command>: error: <message>`` on stderr, exit status 2.

A command finds bad input (an argument out of range, a file that does not load, a bus it cannot open) and
either returns ``fail(command, message)``, or raises :class:`CliError` from ``run`` or any helper ``run``
calls; ``run`` is wrapped by :func:`reports_errors`, which turns the exception into the same line and 2.
Either way nothing has been sent to a device and there is no traceback.  Other exit statuses (1: a run
aborted, a device that did not confirm, a failed build) are each command's own results, not errors.
"""
from __future__ import annotations

import functools
import sys
from typing import Callable

BAD_INPUT = 2


class CliError(Exception):
    """Bad input to a command; the text names what is wrong and where (``file:line`` for a file)."""


def fail(command: str, message: str) -> int:
    """Print ``vsbench <command>: error: <message>`` on stderr and return :data:`BAD_INPUT` (2)."""
    print(f"vsbench {command}: error: {message}", file=sys.stderr)
    return BAD_INPUT


def reports_errors(command: str) -> Callable:
    """Decorator of a command's ``run(args) -> int``: a :class:`CliError` raised inside becomes ``fail``."""
    def wrap(run: Callable) -> Callable:
        @functools.wraps(run)
        def checked(args) -> int:
            try:
                return run(args)
            except CliError as exc:
                return fail(command, str(exc))
        return checked
    return wrap
