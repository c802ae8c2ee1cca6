import numpy as np
import pytest

from pipelines.sim.grid import FORWARD, RIGHT, UP, camera_position, cell_offsets


def test_offsets_are_symmetric_with_the_configured_spacing():
    h, v = cell_offsets(cols=20, rows=20, spacing=0.02)
    assert len(h) == 20 and len(v) == 20
    np.testing.assert_allclose(h, -h[::-1], atol=1e-12)
    np.testing.assert_allclose(np.diff(h), 0.02)
    assert h[0] == pytest.approx(-0.19) and h[-1] == pytest.approx(0.19)


def test_odd_grid_has_a_centre_cell_at_zero():
    h, v = cell_offsets(cols=5, rows=3, spacing=0.1)
    assert h[2] == 0.0 and v[1] == 0.0 and len(v) == 3


@pytest.mark.parametrize("cols,rows,spacing", [(0, 5, 0.02), (5, -1, 0.02), (5, 5, 0.0)])
def test_bad_grid_is_refused(cols, rows, spacing):
    with pytest.raises(ValueError):
        cell_offsets(cols, rows, spacing)


def test_camera_axes_right_is_plus_y_and_up_is_plus_z():
    face = np.array([0.1, 0.0, 1.6])
    pos = camera_position(face, 2.0, offset_h=0.05, offset_v=-0.03)
    np.testing.assert_allclose(pos, [2.1, 0.05, 1.57])
    # right-handed drone frame looking along -x with z up: right = forward x up
    np.testing.assert_allclose(np.cross(FORWARD, UP), RIGHT)
