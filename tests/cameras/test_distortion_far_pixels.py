"""The distortion models' NumPy fast path unprojects the pixels the generic route does.

Reference route: the generic array-API route of the same camera as a batch of one
(``pf.stack``), whose radial first guess is a safeguarded solve at every radius. The fast
path's first guess comes from a table of the radial inverse that ends at the image's
corner; pixels far outside the image (here up to 13 focal lengths out) used to get its
extrapolation and fail to converge (1594 of 20000 such pixels of the first camera were
invalid on the fast path and valid on the generic one).
"""

from __future__ import annotations

import numpy as np
import pytest

import pfields as pf

CAMERAS = [
    pf.BrownConrady(
        640,
        480,
        150.0,
        150.0,
        320.0,
        240.0,
        k1=0.2767,
        k2=0.01474,
        p1=-0.01715,
        p2=0.02673,
        s1=-0.004706,
        s3=-0.01878,
    ),
    pf.BrownConrady(640, 480, 300.0, 300.0, 320.0, 240.0, k1=-0.2, k2=0.01, p1=1e-3, p2=-2e-3),
    pf.ThinPrismFisheye(
        640,
        480,
        100.0,
        100.0,
        320.0,
        240.0,
        k1=0.05,
        k2=-0.01,
        p1=0.01,
        p2=-0.01,
        s1=0.01,
        s3=-0.01,
    ),
]


@pytest.mark.parametrize("camera", CAMERAS, ids=lambda c: type(c).__name__)
def test_far_pixels_unproject_as_the_generic_route(camera):
    rng = np.random.default_rng(0)
    xy = rng.uniform(-2000, 2600, (20000, 2))  # > 4096 points: the table's first guess
    rays, valid = camera.unproject(xy)
    generic_rays, generic_valid = pf.stack([camera]).unproject(xy[None])
    generic_rays, generic_valid = np.asarray(generic_rays)[0], np.asarray(generic_valid)[0]
    assert generic_valid.sum() > 100
    np.testing.assert_array_equal(valid, generic_valid)
    np.testing.assert_allclose(rays[valid], generic_rays[valid], atol=1e-9)
