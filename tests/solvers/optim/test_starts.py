"""A block of starts (solvers/starts.py): the order a scene's starts are refined in."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vlcpose.solvers.optim import starts

_COSTS = st.sampled_from([0.0, 1.0, 2.5, np.inf])


@given(st.tuples(_COSTS, _COSTS, _COSTS, _COSTS))
def test_starts_are_refined_in_the_order_of_their_costs_the_first_of_equal_ones_first(costs):
    assert starts.start_order(costs) == tuple(np.argsort(costs, kind="stable"))


def test_a_start_put_in_a_block_reads_back_where_it_was_put():
    block = np.zeros(3 * starts.START_FIELDS * starts.BLOCK)
    q, t = tuple(np.arange(9.0)), (10.0, 11.0, 12.0)
    at = starts.START_FIELDS * starts.BLOCK + 5
    starts.put_start(block, at, 2, q, t, 7.5)
    assert starts.start_pose(block, at, 2) == (q, t) and starts.cost_of_start(block, at, 2) == 7.5
    assert np.count_nonzero(block) == 9 + 3 + 1 - 1  # q[0] is zero
