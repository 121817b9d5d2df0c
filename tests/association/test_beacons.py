"""Blobs to beacons from their tones (association/beacons.py): what the tones decide, and what
they leave to the geometry, each with its status."""

import numpy as np
import pytest

from vlcpose.association.beacons import ASSIGNMENT_MEANINGS, assign
from vlcpose.sim.photo import luxapose_rig


def test_assignment_reports_what_the_tones_cannot_decide():
    site, _ = luxapose_rig()
    result = assign([2010.0, np.nan, 2990.0, 3005.0, 2250.0, 3700.0], site, sigmas=[10, 0, 10, 10, 300, 5])
    assert result.status.tolist() == ["assigned", "no-tone", "duplicate", "duplicate", "ambiguous", "unknown-tone"]
    assert result.beacon.tolist() == [0, -1, -1, -1, -1, -1]
    assert result.candidates[4].tolist() == [True, True, True, False, False]
    assert result.candidates[2].tolist() == result.candidates[3].tolist() == [False, False, True, False, False]
    assert set(result.status) <= set(ASSIGNMENT_MEANINGS)
    assert np.isnan(result.gate[1]) and result.gate[0] == pytest.approx(4 * np.hypot(10, 20.1))
