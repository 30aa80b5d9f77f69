"""Flips, quarter turns and rotations keep every lens model: the hooks against ``Warped``.

A flip or turn of the image is an orthogonal map ``Q`` of the normalised plane; the
tangential vector ``(p2, p1)`` and the prism vectors ``(s1, s3)``, ``(s2, s4)`` turn with
it. Each hook's camera must image every ray where the generic route (the camera seen
through the transform's pixel map, ``Warped``) does, to 1e-9 px.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pfields as pf
from pfields import testing as pft
from pfields.transforms import HFlip, Rot90, Rotate, VFlip

DIRECTIONAL = {"p1": 1.1e-3, "p2": -7e-4, "s1": 9e-4, "s2": -2e-4, "s3": -5e-4, "s4": 3e-4}
K = {"k1": 0.05, "k2": -0.01}
LENSES = {
    "brown_conrady": pf.BrownConrady(
        40,
        30,
        30.0,
        30.0,
        21.0,
        14.0,
        k1=-0.1,
        k2=0.01,
        k4=0.02,
        **DIRECTIONAL,
        roll=0.3,
        pitch=0.2,
    ),
    "thin_prism_fisheye": pf.ThinPrismFisheye(
        40, 30, 12.0, 12.0, 21.0, 14.0, **K, **DIRECTIONAL, roll=0.3, pitch=0.2
    ),
    "rad_tan_thin_prism_fisheye": pf.RadTanThinPrismFisheye(
        40, 30, 12.0, 12.0, 21.0, 14.0, **K, k5=1e-5, **DIRECTIONAL, roll=0.3, pitch=0.2
    ),
    "kannala_brandt": pf.KannalaBrandt(40, 30, 12.0, 12.0, 21.0, 14.0, **K, roll=0.3, pitch=0.2),
    "fov": pf.FieldOfView(40, 30, 15.0, 15.0, 21.0, 14.0, omega=0.9, roll=0.3, pitch=0.2),
    "division": pf.Division(40, 30, 15.0, 15.0, 21.0, 14.0, k1=-0.2, roll=0.3, pitch=0.2),
    "eucm": pf.EnhancedUnified(
        40, 30, 12.0, 12.0, 21.0, 14.0, alpha=0.6, beta=1.1, roll=0.3, pitch=0.2
    ),
    "double_sphere": pf.DoubleSphere(
        40, 30, 12.0, 12.0, 21.0, 14.0, xi=-0.2, alpha=0.6, roll=0.3, pitch=0.2
    ),
}
TRANSFORMS = {
    "hflip": HFlip(),
    "vflip": VFlip(),
    "rot90": Rot90(1),
    "rot180": Rot90(2),
    "rot270": Rot90(3),
    "rotate": Rotate(0.7),
}


def assert_same_as_warped(cam, transform):
    t = transform.bind(cam.width, cam.height)
    hooked = t.camera(cam)
    assert type(hooked) is type(cam)
    w, h = t.output_size
    warped = pf.Warped(cam, t.matrix, w, h)
    # the hook's camera frame is the original one turned (or mirrored) by q about the axis
    q = t.matrix[:2, :2] / abs(np.linalg.det(t.matrix[:2, :2])) ** 0.5
    xy = np.random.default_rng(0).uniform(0, [w, h], (400, 2))
    ra, va = hooked.unproject(xy)
    rb, vb = warped.unproject(xy)
    assert (va == vb).mean() > 0.99  # only pixels at rounding distance from the domain's edge
    both = va & vb
    turned = np.concatenate([rb[both, :2] @ q.T, rb[both, 2:]], axis=1)
    np.testing.assert_allclose(ra[both], turned, atol=1e-10)
    np.testing.assert_allclose(hooked.project(ra[both])[0], xy[both], atol=1e-9)
    a = warped.up_direction
    np.testing.assert_allclose(hooked.up_direction, [*(q @ a[:2]), a[2]], atol=1e-15)
    fields = pf.perspective_field(hooked), pf.perspective_field(warped)
    pft.assert_fields_close(
        *fields, up_atol=1e-9, latitude_atol=1e-12, valid=fields[0].valid & fields[1].valid
    )


@pytest.mark.parametrize("transform", list(TRANSFORMS), ids=list(TRANSFORMS))
@pytest.mark.parametrize("model", list(LENSES), ids=list(LENSES))
def test_hook_camera_equals_the_warped_camera(model, transform):
    assert_same_as_warped(LENSES[model], TRANSFORMS[transform])


def test_the_rules_for_the_tangential_and_prism_terms():
    cam = LENSES["brown_conrady"]
    p1, p2, s1, s2, s3, s4 = (DIRECTIONAL[n] for n in ("p1", "p2", "s1", "s2", "s3", "s4"))

    def terms(c):
        return (c.p1, c.p2, c.s1, c.s2, c.s3, c.s4)

    assert terms(HFlip().camera(cam)) == (p1, -p2, -s1, -s2, s3, s4)
    assert terms(VFlip().camera(cam)) == (-p1, p2, s1, s2, -s3, -s4)
    assert terms(Rot90(1).camera(cam)) == (-p2, p1, s3, s4, -s1, -s2)
    assert terms(Rot90(2).camera(cam)) == (-p1, -p2, -s1, -s2, -s3, -s4)
    assert HFlip().camera(HFlip().camera(cam)) == cam
    assert isinstance(Rotate(0.3).camera(cam.replace(fy=31.0)), pf.Warped)  # fx ≠ fy


@settings(max_examples=20, deadline=None)
@given(
    cam=pft.cameras(
        models=("brown_conrady", "thin_prism_fisheye", "rad_tan_thin_prism_fisheye"),
        min_size=8,
        max_size=24,
        parameters=dict.fromkeys(DIRECTIONAL, (-0.003, 0.003)),
    ),
    kind=st.sampled_from(list(TRANSFORMS)),
    angle=st.floats(-math.pi, math.pi),
)
def test_random_directional_cameras_keep_their_model(cam, kind, angle):
    transform = Rotate(angle) if kind == "rotate" else TRANSFORMS[kind]
    if kind == "rotate":
        cam = cam.replace(fy=cam.fx)
    pft.assert_equivariant(transform, cam)
    assert type(transform.camera(cam)) is type(cam)
