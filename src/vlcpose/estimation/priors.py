"""The checks of `solve`'s and `solve_points`' gravity prior and bounds, where the solve API's users
look for them: they live with the solvers that take them (`vlcpose.solvers.priors`)."""

from ..solvers.priors import UNIT_TOLERANCE, bounds_box, gravity_priors

__all__ = ["UNIT_TOLERANCE", "bounds_box", "gravity_priors"]
