"""`RefineOptions`: the maximum-likelihood refinement's tunables, seen and set by a user, with
today's numbers as defaults (the constants of `refinement`, `verdict` and `solvers`' test
probability, where the reasons for each number are written)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ...errors import OptionError
from . import refinement, verdict

# Upper-tail probability of the chi-square tests of "ml": a pose consistent with the noise is
# called inconsistent, or a wrong branch taken for a clear one, at most this often.
TEST_PROBABILITY = 1e-6


@dataclass(frozen=True)
class RefineOptions:
    """The Levenberg-Marquardt refinement's tunables (`solvers.optim.refinement`'s docstring says
    what each test does), for `vlcpose.solve`'s "ml" and `vlcpose.solve_points`.

    Parameters
    ----------
    max_iterations : int
        Accepted steps at most per start.
    attempts : int
        Rejected attempts in a row after which a refinement stops.
    damping_start, damping_rejected, damping_floor : float
        Marquardt's relative damping: its start, its least value after a rejected attempt, and
        its floor after accepted ones.
    converged : float
        Stop when the step's predicted decrease is at most this fraction of the sum of squares.
    converged_implausible : float
        The same, looser, for a sum of squares above `implausible` chi-square limits.
    exact_cost : float
        Pixels^2: a sum of squares below it is an exact fit, the refinement stops.
    implausible : float
        In chi-square limits: a minimum beyond is located loosely (`converged_implausible`).
    screen, screen_decrease : float
        A start whose model minimum exceeds `screen` times the larger of the chi-square limit and
        the best minimum found, and whose model promises at most `screen_decrease` of its sum of
        squares, is not refined.
    test_probability : float
        Upper-tail probability of the chi-square tests ("ambiguous", "inconsistent").

    Every value must be finite and positive; `screen_decrease` and `test_probability` below 1.
    A bad one raises `OptionError` naming the field.

    Examples
    --------
    >>> import numpy as np
    >>> import vlcpose
    >>> vlcpose.RefineOptions().max_iterations
    1000
    >>> camera = vlcpose.Camera(fx=800, fy=800, cx=320, cy=240, width=640, height=480)
    >>> luminaire = vlcpose.Luminaire.rectangle(1.2, 0.4, center=(2.5, 2.5, 3.0))
    >>> points = np.array([[378.77, 74.18], [267.69, 74.34], [246.43, 414.35], [368.86, 419.65]])
    >>> options = vlcpose.SolveOptions(sigma_px=0.5, refine=vlcpose.RefineOptions(max_iterations=50))
    >>> np.round(vlcpose.solve(points, camera, luminaire, options=options).pose.position, 3).tolist()
    [3.126, 2.201, 0.359]
    >>> vlcpose.RefineOptions(attempts=0)
    Traceback (most recent call last):
    ...
    vlcpose.errors.OptionError: RefineOptions.attempts must be a positive integer, got 0
    """

    max_iterations: int = refinement.MAX_ITERATIONS
    attempts: int = refinement.ATTEMPTS
    damping_start: float = refinement.DAMPING_START
    damping_rejected: float = refinement.DAMPING_REJECTED
    damping_floor: float = refinement.DAMPING_FLOOR
    converged: float = refinement.CONVERGED
    converged_implausible: float = refinement.CONVERGED_IMPLAUSIBLE
    exact_cost: float = refinement.EXACT_COST
    implausible: float = verdict.IMPLAUSIBLE
    screen: float = refinement.SCREEN
    screen_decrease: float = refinement.SCREEN_DECREASE
    test_probability: float = TEST_PROBABILITY

    def __post_init__(self):
        for field in fields(self):
            value = getattr(self, field.name)
            if field.type == "int":
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise OptionError(f"RefineOptions.{field.name} must be a positive integer, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise OptionError(f"RefineOptions.{field.name} must be a finite positive number, got {value!r}")
        for name in ("screen_decrease", "test_probability"):
            if not getattr(self, name) < 1:
                raise OptionError(f"RefineOptions.{name} must be below 1, got {getattr(self, name)!r}")

        # Made once: a solve of one scene asks for it on every call.
        object.__setattr__(self, "_kernel", _kernel_tuple(self))

    def kernel(self) -> tuple[float, ...]:
        """The tunables the compiled kernels read, as one tuple of floats indexed by `refinement`'s
        AT_ITERATIONS, AT_ATTEMPTS, ... (the test probability is not among them: it sets the
        chi-square limit the kernels are given); `refinement.DEFAULT_TUNING` for the defaults."""
        return self._kernel  # type: ignore[attr-defined]


def _kernel_tuple(options: RefineOptions) -> tuple[float, ...]:
    return (
        float(options.max_iterations),
        float(options.attempts),
        float(options.damping_start),
        float(options.damping_rejected),
        float(options.damping_floor),
        float(options.converged),
        float(options.converged_implausible),
        float(options.exact_cost),
        float(options.implausible),
        float(options.screen),
        float(options.screen_decrease),
    )


DEFAULT = RefineOptions()
DEFAULT_KERNEL = refinement.DEFAULT_TUNING
