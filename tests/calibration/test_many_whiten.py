"""``calibrate_many(..., whiten=True)``: GLS per image inside the joint fit.

Sharing nothing, the joint problem separates: each image's whitened joint fit is that
image's ``calibrate(..., whiten=True)`` (the same whitening, from the same robust fit);
sharing the intrinsics, the whitened joint fit is a fit of the whitened residuals (its
cost is the plain residuals' at its estimate, and its covariance the whitened sandwich).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pfields as pf
from pfields import testing as pft
from pfields.calibration import calibrate, calibrate_many, perturb_field
from pfields.errors import InvalidTypeError


def frames(count: int, seed: int) -> list[pf.Pinhole]:
    rng = np.random.default_rng(seed)
    return [
        pf.Pinhole.from_degrees(
            96,
            72,
            vfov_deg=60.0,
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-30, 30),
            cx=44.0,
            cy=38.0,
        )
        for _ in range(count)
    ]


def smooth_fields(cams: list[pf.Pinhole]) -> list[pf.PerspectiveField]:
    """2° noise smooth over 3 px with 5 % outliers (``perturb_field``'s defaults)."""
    return [perturb_field(pf.perspective_field(c), 10 + i, sigma_px=3) for i, c in enumerate(cams)]


def test_sharing_nothing_whitened_is_each_image_whitened() -> None:
    cams = frames(3, 1)
    fields = smooth_fields(cams)
    joint = calibrate_many(fields, shared=(), whiten=True)
    assert joint.success, joint.message
    for field, result in zip(fields, joint.results, strict=True):
        single = calibrate(field, whiten=True, check_model=False)
        assert "whitened" in single.message
        assert "whitened" in result.message
        assert result.camera is not None
        assert single.camera is not None
        pft.assert_cameras_close(result.camera, single.camera, angle_atol=1e-6, pixel_atol=1e-4)
        for name in ("roll", "pitch", "focal", "cx"):
            assert result.stderr[name] == pytest.approx(single.stderr[name], rel=1e-3)
        # the cost is the plain residuals' at the estimate, as calibrate's
        assert result.cost == pytest.approx(single.cost, rel=1e-6)
    plain = calibrate_many(fields, shared=())
    assert plain.cameras[0].roll != joint.cameras[0].roll  # type: ignore[union-attr]
    assert "whitened" not in plain.message


def test_shared_intrinsics_whitened() -> None:
    cams = frames(4, 2)
    fields = smooth_fields(cams)
    ls = calibrate_many(fields)
    gls = calibrate_many(fields, whiten=True)
    assert gls.success, gls.message
    assert gls.shared == ("focal", "cx", "cy")
    # one set of intrinsics, every image's errors within its standard errors' reach
    focals = {round(c.fy, 9) for c in gls.cameras}  # type: ignore[union-attr]
    assert len(focals) == 1
    for est, cam, result in zip(gls.cameras, cams, gls.results, strict=True):
        assert est is not None
        assert "whitened" in result.message
        assert abs(math.remainder(est.roll - cam.roll, 2 * math.pi)) < 5 * result.stderr["roll"]
        assert abs(est.pitch - cam.pitch) < 5 * result.stderr["pitch"]
        assert 0 < result.stderr["focal"] < math.inf
    # another estimator of the same problem: near least squares', not equal to it
    assert gls.cameras[0].fy == pytest.approx(ls.cameras[0].fy, rel=0.2)  # type: ignore[union-attr]
    assert gls.cameras[0].fy != ls.cameras[0].fy  # type: ignore[union-attr]


def test_whiten_on_clean_frames_stays_exact() -> None:
    cams = frames(3, 3)
    res = calibrate_many([pf.perspective_field(c) for c in cams], whiten=True)
    assert res.success, res.message
    for est, cam in zip(res.cameras, cams, strict=True):
        assert est is not None
        pft.assert_cameras_close(est, cam, angle_atol=1e-9, pixel_atol=1e-7)


def test_whiten_must_be_a_bool() -> None:
    fields = [pf.perspective_field(c) for c in frames(2, 4)]
    with pytest.raises(InvalidTypeError, match="whiten must be a bool"):
        calibrate_many(fields, whiten="yes")  # type: ignore[arg-type]
