import numpy as np
import pytest

import pfields as pf


@pytest.fixture
def camera():
    return pf.Pinhole.from_degrees(48, 32, vfov_deg=62, roll_deg=-7, pitch_deg=11, cx=25.0)


@pytest.fixture
def field_file(tmp_path, camera):
    return pf.save_field(tmp_path / "field.npz", pf.perspective_field(camera), camera=camera)


@pytest.fixture
def panorama_file(tmp_path):
    return pf.write_image(tmp_path / "pano.png", pf.synthetic_panorama(256, 128, seed=2))


def official_npz(path, field):
    gravity = np.transpose(field.up, (2, 0, 1)).astype(np.float32)
    np.savez(path, pred_gravity_original=gravity, pred_latitude_original=np.degrees(field.latitude))
    return path
