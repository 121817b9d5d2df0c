import numpy as np
import pytest

import vlcpose


def test_rectangle_order_size_and_normal():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0))
    np.testing.assert_allclose(lum.vertices_world[0], (1.9, 2.3, 3.0))
    np.testing.assert_allclose(lum.vertices_world[1], (1.9, 2.7, 3.0))
    np.testing.assert_allclose(lum.vertices_world[2], (3.1, 2.7, 3.0))
    assert lum.area == pytest.approx(0.48, rel=1e-12)
    np.testing.assert_allclose(lum.normal, (0, 0, 1), atol=1e-15)
    assert lum.is_level


def test_tilt_about_y_keeps_area_and_tilts_normal():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0), tilt_deg=30.0)
    assert lum.area == pytest.approx(0.48, rel=1e-12)
    assert np.degrees(np.arccos(lum.normal[2])) == pytest.approx(30.0, abs=1e-9)
    np.testing.assert_allclose(lum.center, (2.5, 2.5, 3.0), atol=1e-15)
    assert not lum.is_level


def test_paper_experiment_array_is_level():
    lum = vlcpose.Luminaire(np.array([[0, 0, 175], [0, 40, 175], [40, 40, 175], [40, 0, 175]]) / 100)
    assert lum.is_level and lum.area == pytest.approx(0.16)


@pytest.mark.parametrize(
    "vertices, match",
    [
        ([[0, 0, 0], [0, 1, 0], [1, 1, 0], [1.1, 0, 0]], "parallelogram"),
        ([[0, 0, 0], [1, 1, 0], [0, 1, 0], [1, 0, 0]], "parallelogram"),
        ([[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0]], "edge"),
        ([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]], "degenerate"),
        ([[0, 0, 0], [0, 1, 0.05], [1, 1, 0], [1, 0, 0.05]], "parallelogram|planar"),
    ],
)
def test_invalid_geometry_raises(vertices, match):
    with pytest.raises(vlcpose.LuminaireError, match=match):
        vlcpose.Luminaire(vertices)


def test_tolerance_admits_millimetre_quantisation():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.2, (2.5, 2.5, 3.0), tilt_deg=7.0)
    quantised = np.round(lum.vertices_world, 3)
    assert vlcpose.Luminaire(quantised).area == pytest.approx(lum.area, rel=1e-2)


def test_the_normal_faces_up_whichever_way_the_order_runs():
    lum = vlcpose.Luminaire.rectangle(1.2, 0.4, (2.5, 2.5, 3.0), tilt_deg=20.0)
    reversed_order = vlcpose.Luminaire(lum.vertices_world[[0, 3, 2, 1]])
    assert lum.order_sign == -1.0 and reversed_order.order_sign == 1.0  # rectangle() runs clockwise from above
    np.testing.assert_allclose(reversed_order.normal, lum.normal, atol=1e-15)
    np.testing.assert_allclose(lum.normal, -lum.order_normal, atol=1e-15)
    assert lum.normal[2] > 0 and not lum.normal.flags.writeable


def test_vertical_normal_keeps_vertex_order():
    lum = vlcpose.Luminaire([[0, 0, 0], [0, 0, 1], [1, 0, 1], [1, 0, 0]])
    np.testing.assert_allclose(lum.normal, lum.order_normal)
    assert abs(lum.normal[1]) == pytest.approx(1.0)


def test_bad_arrays_raise_shape_and_finiteness_errors():
    with pytest.raises(vlcpose.ShapeError, match="vertices_world.*shape"):
        vlcpose.Luminaire([[0, 0, 0], [0, 1, 0], [1, 1, 0]])
    with pytest.raises(vlcpose.NonFiniteError, match="vertices_world.*finite"):
        vlcpose.Luminaire([[0, 0, 0], [0, 1, 0], [1, 1, 0], [1, np.nan, 0]])


def test_parameters_pack_the_geometry_read_only():
    lum = vlcpose.Luminaire.rectangle(0.4, 0.2, (1.0, 2.0, 3.0), tilt_deg=20.0)
    p = lum.parameters
    np.testing.assert_array_equal(p[:12].reshape(4, 3), lum.vertices_world)
    np.testing.assert_array_equal(p[12:15], lum.order_normal)
    np.testing.assert_array_equal(p[15:24].reshape(3, 3), lum.world_from_luminaire)
    np.testing.assert_array_equal(p[24:32].reshape(4, 2), lum.vertices_luminaire)
    assert (p[32], p[33], p[34]) == (lum.area, 0.0, lum.order_sign)
    assert p.shape == (35,) and not p.flags.writeable
    assert vlcpose.Luminaire.rectangle(0.4, 0.2, (1.0, 2.0, 3.0)).parameters[33] == 1.0
