"""The registry, and the proof of the design: a model defined here, with no other change.

``Equidistant`` (``r = f·θ``, the fisheye of many action cameras) is one class and one
``register_model`` call. Registered, it gets fields (finite differences), crops, resizes
and flips that keep its model, file I/O with the camera, calibration on a clean field,
rendering from a panorama and ``pfields.testing.cameras`` — every law of
``pfields.testing.laws``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields import testing as pft
from pfields.cameras import IntrinsicCamera, register_model, unregister_model
from pfields.testing import laws


@dataclasses.dataclass(frozen=True)
class Equidistant(IntrinsicCamera):
    """Equidistant fisheye: a ray ``θ`` off the axis lands ``f·θ`` from the principal point."""

    model = "equidistant"
    mirror_symmetric = True
    quarter_turn_symmetric = True

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    roll: float = 0.0
    pitch: float = 0.0

    def _project_c(self, sx, sy, sz):
        norm = np.sqrt(sx * sx + sy * sy + sz * sz)
        planar = np.hypot(sx, sy)
        theta = np.arctan2(planar, sz)
        scale = np.where(planar > 0, theta / np.where(planar > 0, planar, 1.0), 1.0 / norm)
        return self.fx * sx * scale + self.cx, self.fy * sy * scale + self.cy, theta < math.pi

    def _unproject_c(self, x, y):
        mx, my = (x - self.cx) / self.fx, (y - self.cy) / self.fy
        theta = np.hypot(mx, my)
        k = np.where(theta > 0, np.sin(theta) / np.where(theta > 0, theta, 1.0), 1.0)
        return k * mx, k * my, np.cos(theta), theta < math.pi


@pytest.fixture
def equidistant():
    register_model(Equidistant)
    yield Equidistant.model
    unregister_model(Equidistant.model)


@pytest.mark.parametrize("law", sorted(laws.LAWS))
def test_a_model_defined_in_a_test_obeys_every_law(equidistant, law):
    laws.LAWS[law](equidistant, max_examples=15)


def test_the_new_model_is_everywhere_by_registration(equidistant, tmp_path):
    assert pf.MODELS["equidistant"] is Equidistant
    cam = Equidistant.from_fov(48, 36, math.radians(150), roll=0.2, pitch=0.5, cx=22.0)
    # a 150° view: the ray 75° off the axis lands H/2 from the centre, r = f·θ
    assert cam.fy == pytest.approx(18 / math.radians(75))
    field = pf.perspective_field(cam)  # finite differences: the model has no derivative
    assert field.valid.all()
    crop = pf.transforms.Crop(4, 3, 30, 20).camera(cam)
    assert isinstance(crop, Equidistant)
    assert crop.cx == 18.0
    assert isinstance(pf.transforms.HFlip().camera(cam), Equidistant)
    assert isinstance(pf.transforms.Rotate(0.3).camera(cam), pf.Warped)  # no rotation rule
    path = pf.save_field(tmp_path / "f.npz", field, camera=cam)
    assert pf.load_camera(path) == cam
    res = pf.calibrate(field, model="equidistant")
    assert res.success, res.message
    pft.assert_cameras_close(res.camera, cam, angle_atol=1e-7, pixel_atol=1e-5)
    view = pf.render(pf.synthetic_panorama(128, 64), cam)
    assert view.valid.all()
    sampled = pf.sample_cameras(3, 0, model="equidistant", width=32, height=24)
    assert all(isinstance(c, Equidistant) for c in sampled)


def test_registry_refuses_what_it_cannot_hold():
    with pytest.raises(pf.InvalidTypeError, match=r"subclass of pfields\.Camera"):
        register_model(int)
    twin = type("Twin", (Equidistant,), {"model": "pinhole"})
    with pytest.raises(pf.InvalidInputError, match="already registered"):
        register_model(twin)
    with pytest.raises(pf.InvalidInputError, match="no camera model"):
        unregister_model("nope")
    with pytest.raises(pf.InvalidInputError, match="unknown camera model"):
        pf.camera_from_dict({"model": "equidistant", "width": 2})
    assert register_model(pf.Pinhole) is pf.Pinhole  # registering again is a no-op
