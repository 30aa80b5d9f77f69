"""The registry, and the proof of the design: a model defined here, with no other change.

``Equidistant`` (``r = f·θ``, the fisheye of many action cameras) is one class and one
``register_model`` call. Registered, it gets fields (finite differences), crops, resizes
and flips that keep its model, file I/O with the camera, calibration on a clean field,
rendering from a panorama and ``pfields.testing.cameras`` — every law of
``pfields.testing.laws``. Its two kernels follow the array-API rules (``docs/backends.md``),
so the same class is also batched and differentiable on torch.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
from pfields import testing as pft
from pfields._backend import namespace
from pfields.cameras import IntrinsicCamera, register_model, unregister_model
from pfields.cameras._math import norm2, ratio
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
        xp = namespace(sx, sy, sz)
        planar = norm2(sx, sy)
        theta = xp.atan2(planar, sz)
        # θ / ρ, which is 1 / sz on the axis (ρ = 0): both operands finite, for gradients
        scale = ratio(theta, planar, 1.0 / xp.where(sz > 0, sz, 1.0))
        return self.fx * sx * scale + self.cx, self.fy * sy * scale + self.cy, theta < math.pi

    def _unproject_c(self, x, y):
        xp = namespace(x, y)
        mx, my = (x - self.cx) / self.fx, (y - self.cy) / self.fy
        theta = norm2(mx, my)
        k = ratio(xp.sin(theta), theta, 1.0)
        return k * mx, k * my, xp.cos(theta), theta < math.pi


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


def test_the_new_model_is_batched_and_differentiable_on_torch(equidistant):
    torch = pytest.importorskip("torch")
    cams = pf.sample_cameras(3, 1, model="equidistant", width=24, height=18)
    batch = pf.stack(cams, like=torch.empty(0, dtype=torch.float64))
    field = pf.perspective_field(batch)
    assert tuple(field.up.shape) == (3, 18, 24, 2)
    for i, cam in enumerate(cams):
        want = pf.perspective_field(cam)
        valid = field.valid[i].numpy()
        np.testing.assert_array_equal(valid, want.valid)
        np.testing.assert_allclose(field.up[i].numpy()[valid], want.up[valid], atol=1e-8)
        lat = field.latitude[i].numpy()
        np.testing.assert_allclose(lat[valid], want.latitude[valid], atol=1e-8)
    # d(Σ latitude)/d fx by autograd equals a central difference of the NumPy path
    cam = cams[0]
    fx = torch.tensor(cam.fx, dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(
        pf.perspective_field(dataclasses.replace(cam, fx=fx)).latitude.sum(), fx
    )
    h = 1e-6 * cam.fx
    plus = pf.perspective_field(dataclasses.replace(cam, fx=cam.fx + h)).latitude.sum()
    minus = pf.perspective_field(dataclasses.replace(cam, fx=cam.fx - h)).latitude.sum()
    assert float(grad) == pytest.approx((plus - minus) / (2 * h), rel=1e-5)
