import numpy as np

import pfields as pf


def test_import_and_field_shapes():
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=10, pitch_deg=-5)
    field = pf.perspective_field(cam)
    assert field.up.shape == (48, 64, 2)
    assert field.latitude.shape == (48, 64)
    assert field.valid.all()
    assert np.allclose(np.linalg.norm(field.up, axis=-1), 1.0)
