"""The uniform result of every statics solve: ``solve(robot, inputs, guess=None) -> Solution`` (models/registry.py)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Solution:
    """Result of ``solve(robot, inputs, guess=None)``.

    shape: (K, 3) points along the backbone in the base frame, base first, m.
    tip_position: (3,) tip position, m.  tip_rotation: (3, 3) tip frame in the base frame.
    internal: model-specific internal forces (N, N*m) by name, e.g. rod forces, base wrench.
    residual: norm of the equilibrium/constraint residual at the returned state (model units, stated
    by the model).  tolerance: the tolerance ``converged`` was judged against.
    state: the solver's unknowns at the solution, usable as ``guess`` for a warm start.
    """

    shape: np.ndarray
    tip_position: np.ndarray
    tip_rotation: np.ndarray
    residual: float
    tolerance: float
    iterations: int
    converged: bool
    message: str = ""
    internal: dict = field(default_factory=dict)
    state: np.ndarray | None = None

    def __post_init__(self) -> None:
        # A solve never reports converged with a residual above its tolerance.
        if self.converged and not (self.residual <= self.tolerance):
            object.__setattr__(self, "converged", False)
            object.__setattr__(
                self, "message",
                f"{self.message}; residual {self.residual:.3e} above tolerance {self.tolerance:.3e}".lstrip("; "),
            )

    @property
    def tip(self) -> np.ndarray:
        """Tip position, m (alias of ``tip_position``)."""
        return self.tip_position
