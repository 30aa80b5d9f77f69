"""Points at the image of the fold's rim: the same validity on both routes, and no lone tail.

A point just beyond the image of the fold circle, but inside the margin of the table the
routes use to skip points (``Domain.outside``), has no preimage in the fold's disc: its
Newton steps leave the disc and are pulled back halfway to the rim, step after step, while
its residual tends to a positive limit. Before ``STALL_PROGRESS`` it iterated ~40 steps to
rounding (alone: at Python's cost per step); now a decrease by less than ``STALL_PROGRESS``
of the best residual counts as none. Points just inside the fold's image converge (valid).
Reference: the generic array-API route (``pf.stack``, a batch of one).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields.cameras._distortion_lens import DistortionLens
from pfields.cameras._distortion_solve import undistort
from pfields.cameras._undistort import NEWTON, STALL_STEPS

WIDE = math.radians(150)
CAMERAS = [
    pf.ThinPrismFisheye.from_fov(1280, 720, WIDE, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3),
    pf.RadTanThinPrismFisheye.from_fov(1280, 720, WIDE, k1=0.03, k2=-0.005, p1=1e-3, s1=1e-3),
    pf.BrownConrady.from_fov(640, 480, 1.4, k1=-0.25, p1=2e-3, p2=1e-3),
]


def rim_image(cam: DistortionLens, n: int = 97) -> np.ndarray:
    """Normalised points of the fold circle's image, ``(n, 2)``."""
    phi = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    rc = cam.fold_radius
    x, y, *_ = cam._distort(rc * np.cos(phi), rc * np.sin(phi), jacobian=False)
    return np.stack([x, y], axis=-1)


@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: type(c).__name__)
@pytest.mark.parametrize("scale", [1.0 + 3e-7, 1.0 - 1e-3])
def test_rim_points_as_the_generic_route(cam, scale):
    m = scale * rim_image(cam)
    xy = m * np.array([cam.fx, cam.fy]) + np.array([cam.cx, cam.cy])
    rays, valid = cam.unproject(xy)
    generic_rays, generic_valid = pf.stack([cam]).unproject(xy[None])
    generic_valid = np.asarray(generic_valid)[0]
    np.testing.assert_array_equal(valid, generic_valid)
    if scale < 1:  # inside the fold's image: every point has its preimage
        assert valid.all()
        np.testing.assert_allclose(rays, np.asarray(generic_rays)[0], atol=1e-9)
    else:  # no preimage in the disc (a few may round inside)
        assert valid.mean() < 0.5


@pytest.mark.parametrize("cam", CAMERAS[:2], ids=lambda c: type(c).__name__)
def test_a_point_beyond_the_rim_stops_early(cam, monkeypatch):
    """Each point alone: at most the Newton steps, the stall test and a few more."""
    distort = type(cam)._distort
    calls = []

    def counted(self, x, y, *, jacobian):
        calls.append(np.size(x))
        return distort(self, x, y, jacobian=jacobian)

    monkeypatch.setattr(type(cam), "_distort", counted)
    longest, tried = 0, 0
    for mx, my in 1.000001 * rim_image(cam, 24):
        calls.clear()
        _, _, ok, _ = undistort(cam, np.array([mx]), np.array([my]))
        tried += len(calls) > 1  # 1: not tried (beyond the table of the fold's image)
        longest = max(longest, len(calls))
        assert not ok[0]
    assert tried > 0
    assert longest <= NEWTON + 4 * STALL_STEPS + 8, longest
