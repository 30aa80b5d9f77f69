"""pfields.interop.colmap: every COLMAP model name, round trips, and pycolmap agreement.

The agreement tests build each camera *through* ``camera_from_colmap`` and compare it with
``pycolmap.Camera`` built from the same ``(model, width, height, params)``: projections to
1e-9 px, rays to 1e-10 rad where COLMAP's own iterative inverse has converged (its Newton
stops at a step of 1e-5, so near folds its rays reproject only to ~1e-10 of the focal).
COLMAP images rays in front of the camera only; its FOV model uses second-order series
within ``r < 0.01`` of the centre (errors ~1e-8): those points are left out.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import pfields as pf
from pfields.interop import colmap
from pfields.interop.colmap import ColmapCamera, camera_from_colmap, camera_to_colmap
from pfields.testing import cameras, drawable_models

W, H = 640, 480
F, FY, CX, CY = 300.0, 304.0, 322.0, 236.5
KB = [0.05, -0.012, 2e-3, -4e-4]
# One generic parameter vector per COLMAP model (no zeros: each is its most specific model).
CASES: dict[str, tuple[type, list[float]]] = {
    "SIMPLE_PINHOLE": (pf.Pinhole, [F, CX, CY]),
    "PINHOLE": (pf.Pinhole, [F, FY, CX, CY]),
    "SIMPLE_RADIAL": (pf.BrownConrady, [F, CX, CY, -0.2]),
    "RADIAL": (pf.BrownConrady, [F, CX, CY, -0.2, 0.05]),
    "OPENCV": (pf.BrownConrady, [F, FY, CX, CY, -0.2, 0.05, 1e-3, -2e-3]),
    "FULL_OPENCV": (
        pf.BrownConrady,
        [F, FY, CX, CY, -0.2, 0.05, 1e-3, -2e-3, 0.01, 0.05, 0.01, -2e-3],
    ),
    "SIMPLE_FISHEYE": (pf.KannalaBrandt, [F, CX, CY]),
    "FISHEYE": (pf.KannalaBrandt, [F, FY, CX, CY]),
    "SIMPLE_RADIAL_FISHEYE": (pf.KannalaBrandt, [F, CX, CY, 0.05]),
    "RADIAL_FISHEYE": (pf.KannalaBrandt, [F, CX, CY, 0.05, -0.012]),
    "OPENCV_FISHEYE": (pf.KannalaBrandt, [F, FY, CX, CY, *KB]),
    "THIN_PRISM_FISHEYE": (
        pf.ThinPrismFisheye,
        [F, FY, CX, CY, KB[0], KB[1], 1e-3, -2e-3, KB[2], KB[3], 1e-3, -7e-4],
    ),
    "RAD_TAN_THIN_PRISM_FISHEYE": (
        pf.RadTanThinPrismFisheye,
        [F, FY, CX, CY, *KB, 1e-4, -2e-5, -2e-3, 1e-3, 1e-3, 2e-4, -7e-4, 3e-4],
    ),
    "FOV": (pf.FieldOfView, [F, FY, CX, CY, 0.9]),
    "SIMPLE_DIVISION": (pf.Division, [F, CX, CY, -0.2]),
    "DIVISION": (pf.Division, [F, FY, CX, CY, 0.1]),
    "EUCM": (pf.EnhancedUnified, [F, FY, CX, CY, 0.6, 1.1]),
    "EQUIRECTANGULAR": (pf.Equirectangular, [W, W / 2]),
}


def test_every_colmap_model_is_covered():
    assert set(CASES) == set(colmap.COLMAP_MODELS)
    pycolmap = pytest.importorskip("pycolmap")
    names = set(pycolmap.CameraModelId.__members__) - {"INVALID"}
    assert names == set(colmap.COLMAP_MODELS)
    for name, params in colmap.COLMAP_MODELS.items():
        info = pycolmap.Camera(model=name, width=W, height=H, params=[]).params_info
        assert tuple(s.strip() for s in info.split(",")) == params, name


@pytest.mark.parametrize("name", list(CASES))
def test_round_trip_gives_back_model_and_params(name):
    cls, params = CASES[name]
    cam = camera_from_colmap(name, W, H, params, roll=0.2, pitch=-0.1)
    assert type(cam) is cls
    assert (cam.roll, cam.pitch) == (0.2, -0.1)
    assert camera_to_colmap(cam) == ColmapCamera(name, W, H, tuple(float(p) for p in params))


def test_parameters_land_where_the_docs_say():
    cam = camera_from_colmap(
        "RAD_TAN_THIN_PRISM_FISHEYE", W, H, CASES["RAD_TAN_THIN_PRISM_FISHEYE"][1]
    )
    assert (cam.k1, cam.k6, cam.p2, cam.p1, cam.s1, cam.s4) == (
        KB[0],
        -2e-5,
        -2e-3,
        1e-3,
        1e-3,
        3e-4,
    )
    cam = camera_from_colmap("THIN_PRISM_FISHEYE", W, H, CASES["THIN_PRISM_FISHEYE"][1])
    assert (cam.k3, cam.k4, cam.s1, cam.s2, cam.s3, cam.s4) == (KB[2], KB[3], 1e-3, 0, -7e-4, 0)
    cam = camera_from_colmap("EQUIRECTANGULAR", W, H, [W, H])
    assert cam == pf.Equirectangular.panorama(W, H)
    cam = camera_from_colmap("SIMPLE_DIVISION", W, H, [F, CX, CY, -0.2])
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.k1) == (F, F, CX, CY, -0.2)


def test_zeros_give_the_most_specific_model_of_the_same_camera():
    cam = camera_from_colmap("FULL_OPENCV", W, H, [F, F, CX, CY, -0.2] + [0.0] * 7)
    assert camera_to_colmap(cam) == ("SIMPLE_RADIAL", W, H, (F, CX, CY, -0.2))
    assert camera_from_colmap(*camera_to_colmap(cam)) == cam
    cam = camera_from_colmap("OPENCV_FISHEYE", W, H, [F, FY, CX, CY, 0, 0, 0, 0])
    assert camera_to_colmap(cam).model == "FISHEYE"
    cam = camera_from_colmap("OPENCV", W, H, [F, FY, CX, CY, 0.1, 0, 0, 0])
    assert camera_to_colmap(cam).model == "OPENCV"  # two focals: RADIAL has one
    cam = camera_from_colmap("OPENCV", W, H, [F, FY, CX, CY, 0, 0, 0, 0])
    assert type(cam) is pf.BrownConrady
    assert camera_to_colmap(cam).model == "OPENCV"


def test_unified_becomes_eucm_with_beta_one():
    cam = pf.UnifiedSpherical(W, H, F, FY, CX, CY, xi=0.8)
    model, w, h, params = camera_to_colmap(cam)
    assert model == "EUCM"
    assert params[-1] == 1.0
    eucm = camera_from_colmap(model, w, h, params)
    rays, valid = cam.unproject(np.random.default_rng(0).uniform([0, 0], [W, H], (500, 2)))
    a, va = cam.project(rays[valid])
    b, vb = eucm.project(rays[valid])
    assert va.all()
    assert vb.all()
    np.testing.assert_allclose(a, b, atol=1e-9)


# -- pycolmap agreement ------------------------------------------------------------------


def _rays_in_front(cam, n=3000, seed=0):
    rng = np.random.default_rng(seed)
    top = min(cam.max_angle, math.radians(89)) if hasattr(cam, "max_angle") else 1.5
    theta = rng.uniform(0, top, n)
    phi = rng.uniform(0, 2 * math.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def _away_from_colmap_series(name, radius):
    """COLMAP's FOV switches to second-order series (errors ~1e-8) below a normalised radius
    of 0.01: the ray's ``|(x, y)|/z`` when projecting, the pixel's when unprojecting."""
    if name != "FOV":
        return np.ones(len(radius), dtype=bool)
    return radius > 0.011


def _pixel_radius(cam, xy):
    return np.hypot((xy[:, 0] - cam.cx) / cam.fx, (xy[:, 1] - cam.cy) / cam.fy)


def _ray_radius(rays):
    return np.hypot(rays[:, 0], rays[:, 1]) / rays[:, 2]


def _angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), (a * b).sum(axis=1))


@pytest.mark.parametrize("name", list(CASES))
def test_projection_equals_pycolmap(name):
    pycolmap = pytest.importorskip("pycolmap")
    reference = pycolmap.Camera(model=name, width=W, height=H, params=CASES[name][1])
    cam = camera_from_colmap(reference)
    assert cam == camera_from_colmap(name, W, H, CASES[name][1])
    rays = _rays_in_front(cam)
    xy, valid = cam.project(rays)
    near = valid & (np.abs(xy - [W / 2, H / 2]).max(axis=1) < 2 * W)
    near &= _away_from_colmap_series(name, _ray_radius(rays))
    assert near.mean() > 0.3
    np.testing.assert_allclose(xy[near], reference.img_from_cam(rays[near]), rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", list(CASES))
def test_unprojection_equals_pycolmap(name):
    pycolmap = pytest.importorskip("pycolmap")
    reference = pycolmap.Camera(model=name, width=W, height=H, params=CASES[name][1])
    cam = camera_from_colmap(reference)
    xy = np.random.default_rng(1).uniform([0, 0], [W, H], (3000, 2))
    xy = xy[_away_from_colmap_series(name, _pixel_radius(cam, xy))]
    rays, valid = cam.unproject(xy)
    front = valid & (rays[:, 2] > 1e-3)
    if name == "EQUIRECTANGULAR":
        front = valid  # a panorama's rays go every way; COLMAP's too
    front &= _away_from_colmap_series(name, _ray_radius(np.nan_to_num(rays, nan=1.0)))
    assert front.mean() > 0.3
    np.testing.assert_allclose(reference.img_from_cam(rays[front]), xy[front], rtol=0, atol=1e-9)
    ref = reference.cam_ray_from_img(xy[front])
    converged = np.abs(reference.img_from_cam(ref) - xy[front]).max(axis=1) < 1e-9
    assert converged.mean() > 0.5
    assert _angle(rays[front], ref)[converged].max() < 1e-10


# -- properties --------------------------------------------------------------------------

_TWO_FOCALS = {n for n, p in colmap.COLMAP_MODELS.items() if p[:2] == ("fx", "fy")}


@st.composite
def _colmap_cameras(draw):
    """A generic COLMAP camera: no zero distortion term, ``fx ≠ fy`` where it has both."""
    name = draw(st.sampled_from(sorted(colmap.COLMAP_MODELS)))
    if name == "EQUIRECTANGULAR":
        w = draw(st.integers(2, 4000))
        return ColmapCamera(name, w, draw(st.integers(2, 2000)), (float(w), float(w) / 2))
    nonzero = {"allow_nan": False, "allow_subnormal": False}
    f = draw(st.floats(50, 3000))
    values = []
    for param in colmap.COLMAP_MODELS[name]:
        if param in ("f", "fx"):
            values.append(f)
        elif param == "fy":
            values.append(f * (1 + draw(st.sampled_from([-1, 1])) * draw(st.floats(1e-6, 0.2))))
        elif param in ("cx", "cy"):
            values.append(draw(st.floats(-100, 2000)))
        elif param == "omega":
            values.append(draw(st.floats(1e-3, 2.5)))
        elif param == "alpha":
            values.append(draw(st.floats(1e-3, 0.99)))
        elif param == "beta":
            values.append(draw(st.floats(0.2, 3.0)))
        else:
            scale = 0.3 if param.startswith("k") else 0.01
            magnitude = draw(st.floats(1e-6 * scale, scale, **nonzero))
            values.append(draw(st.sampled_from([-1.0, 1.0])) * magnitude)
    return ColmapCamera(name, draw(st.integers(2, 4000)), draw(st.integers(2, 4000)), tuple(values))


@given(_colmap_cameras(), st.floats(-3, 3), st.floats(-1.5, 1.5))
def test_colmap_round_trip_property(c, roll, pitch):
    cam = camera_from_colmap(*c, roll=roll, pitch=pitch)
    assert camera_to_colmap(cam) == c
    assert c.model in _TWO_FOCALS or cam.fx == cam.fy


def _equirectangular_representable(cam):
    return math.isclose(cam.cx, math.pi * cam.fx, rel_tol=1e-12) and math.isclose(
        cam.cy, math.pi * cam.fy / 2, rel_tol=1e-12
    )


#: Whether COLMAP has a model of a camera, for every registered model — stated independently
#: of the module's table. A model added to the registry must be added here (a test checks).
COLMAP_HAS = {
    "pinhole": lambda cam: True,
    "unified": lambda cam: True,  # as COLMAP's EUCM with beta = 1
    "equirectangular": _equirectangular_representable,
    "brown_conrady": lambda cam: cam.s1 == cam.s2 == cam.s3 == cam.s4 == 0,
    "kannala_brandt": lambda cam: True,
    "thin_prism_fisheye": lambda cam: cam.s2 == cam.s4 == 0,
    "rad_tan_thin_prism_fisheye": lambda cam: True,
    "fov": lambda cam: True,
    "division": lambda cam: True,
    "eucm": lambda cam: True,
    "double_sphere": lambda cam: False,
    "warped": lambda cam: False,
}


def _representable(cam):
    """Whether COLMAP has a model of ``cam``; an unknown model fails (never assumed)."""
    assert cam.model in COLMAP_HAS, f"state in COLMAP_HAS whether COLMAP has {cam.model!r}"
    return COLMAP_HAS[cam.model](cam)


def test_the_representability_table_covers_every_registered_model():
    assert set(COLMAP_HAS) == set(pf.cameras.MODELS)
    unknown = dataclasses.make_dataclass("Unknown", [])  # a camera of an unregistered model
    fake = unknown()
    fake.model = "not_a_model"
    with pytest.raises(AssertionError, match="state in COLMAP_HAS"):
        _representable(fake)


@given(cameras(models=drawable_models(), max_size=64))
def test_every_registered_model_round_trips_or_is_refused(cam):
    if not _representable(cam):
        with pytest.raises(pf.PFieldsError, match="camera"):
            camera_to_colmap(cam)
        return
    c = camera_to_colmap(cam)
    assert isinstance(c.model, str)
    assert (c.width, c.height) == (cam.width, cam.height)
    back = camera_from_colmap(*c, roll=cam.roll, pitch=cam.pitch)
    if isinstance(cam, pf.UnifiedSpherical):
        assert type(back) is pf.EnhancedUnified
        assert back.beta == 1.0
        rays, valid = cam.unproject(np.array([[0.5, 0.5], [cam.width / 3, cam.height / 2]]))
        a, _ = back.project(rays[valid])
        b, _ = cam.project(rays[valid])
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(cam.fx, 1))
    else:
        assert back == cam
        assert camera_to_colmap(back) == c


@given(cameras(models=("pinhole", "brown_conrady", "kannala_brandt", "division"), max_size=64))
def test_brown_conrady_and_thin_prism_with_unrepresentable_terms_are_refused(cam):
    bc = pf.BrownConrady(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, s2=1e-3)
    with pytest.raises(pf.InvalidInputError, match=r"s2 = 0\.001"):
        camera_to_colmap(bc)
    tp = pf.ThinPrismFisheye(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, s4=-1e-3)
    with pytest.raises(pf.InvalidInputError, match=r"s4 = -0\.001"):
        camera_to_colmap(tp)


# -- bad input ---------------------------------------------------------------------------


def test_bad_input_names_the_argument():
    with pytest.raises(pf.InvalidInputError, match="model must be a COLMAP camera model name"):
        camera_from_colmap("OPENCV5", W, H, [1, 2, 3])
    with pytest.raises(
        pf.InvalidInputError, match=r"params of SIMPLE_RADIAL must be \(f, cx, cy, k\)"
    ):
        camera_from_colmap("SIMPLE_RADIAL", W, H, [F, CX, CY])
    with pytest.raises(pf.InvalidInputError, match="params must be finite"):
        camera_from_colmap("PINHOLE", W, H, [F, math.nan, CX, CY])
    with pytest.raises(pf.InvalidInputError, match="width"):
        camera_from_colmap("PINHOLE", 0, H, [F, F, CX, CY])
    with pytest.raises(pf.InvalidInputError, match="needs width, height and params"):
        camera_from_colmap("PINHOLE")
    with pytest.raises(pf.InvalidInputError, match="fx"):
        camera_from_colmap("SIMPLE_PINHOLE", W, H, [-F, CX, CY])
    with pytest.raises(pf.InvalidInputError, match="alpha"):
        camera_from_colmap("EUCM", W, H, [F, F, CX, CY, 1.5, 1.0])
    with pytest.raises(pf.InvalidInputError, match="w, h"):
        camera_from_colmap("EQUIRECTANGULAR", W, H, [-W, H])
    with pytest.raises(pf.InvalidTypeError, match="model must be a COLMAP model name"):
        camera_from_colmap(3, W, H, [F, CX, CY])
    with pytest.raises(pf.InvalidTypeError, match="camera must be a pfields camera"):
        camera_to_colmap("PINHOLE")
    with pytest.raises(pf.InvalidTypeError, match="no model of a DoubleSphere"):
        camera_to_colmap(pf.DoubleSphere(W, H, F, F, CX, CY, xi=-0.2, alpha=0.5))
    warped = pf.Warped(pf.Pinhole(W, H, F, F, CX, CY), np.eye(3), W, H)
    with pytest.raises(pf.InvalidTypeError, match="no model of a Warped"):
        camera_to_colmap(warped)
    with pytest.raises(pf.InvalidInputError, match="EQUIRECTANGULAR is a panorama"):
        camera_to_colmap(pf.Equirectangular(W, H, 100.0, 100.0, 10.0, CY))


def test_a_pycolmap_camera_with_extra_arguments_is_refused():
    pycolmap = pytest.importorskip("pycolmap")
    c = pycolmap.Camera(model="PINHOLE", width=W, height=H, params=[F, FY, CX, CY])
    with pytest.raises(pf.InvalidInputError, match=r"come from the pycolmap\.Camera"):
        camera_from_colmap(c, W, H)


@given(_colmap_cameras(), st.integers(0, 2**32 - 1))
def test_random_cameras_project_as_pycolmap(c, seed):
    pycolmap = pytest.importorskip("pycolmap")
    if c.model == "FOV" and c.params[-1] < 0.01:
        return  # COLMAP's second-order series for small ω (errors ~1e-8 of the focal)
    cam = camera_from_colmap(*c)
    reference = pycolmap.Camera(model=c.model, width=c.width, height=c.height, params=c.params)
    rays = _rays_in_front(cam, n=200, seed=seed)
    xy, valid = cam.project(rays)
    size = max(c.width, c.height)
    near = valid & (np.abs(xy - [c.width / 2, c.height / 2]).max(axis=1) < 2 * size)
    near &= _away_from_colmap_series(c.model, _ray_radius(rays))
    if c.model == "EQUIRECTANGULAR":
        near &= np.abs(rays[:, 0]) + np.abs(rays[:, 2]) > 1e-9  # COLMAP's own pole test
    np.testing.assert_allclose(xy[near], reference.img_from_cam(rays[near]), rtol=0, atol=1e-9)


@given(_colmap_cameras(), st.integers(0, 2**32 - 1))
def test_random_cameras_unproject_as_pycolmap(c, seed):
    pycolmap = pytest.importorskip("pycolmap")
    if c.model == "FOV" and c.params[-1] < 0.01:
        return  # COLMAP's second-order series for small ω (errors ~1e-8 of the focal)
    cam = camera_from_colmap(*c)
    reference = pycolmap.Camera(model=c.model, width=c.width, height=c.height, params=c.params)
    xy = np.random.default_rng(seed).uniform([0, 0], [c.width, c.height], (200, 2))
    xy = xy[_away_from_colmap_series(c.model, _pixel_radius(cam, xy))]
    rays, valid = cam.unproject(xy)
    front = valid & ((rays[:, 2] > 1e-3) | (c.model == "EQUIRECTANGULAR"))
    front &= _away_from_colmap_series(c.model, _ray_radius(np.nan_to_num(rays, nan=1.0)))
    np.testing.assert_allclose(reference.img_from_cam(rays[front]), xy[front], rtol=0, atol=1e-9)
    ref = reference.cam_ray_from_img(xy[front])
    # COLMAP's Newton stops at a step of 1e-5: near a fold its ray can reproject 1e-9 px
    # off and still be 1e-10 rad away; compare where it has converged to 1e-10 px. Past a
    # fold a pixel has a second ray, which COLMAP's Newton may find: compare where
    # COLMAP's ray lies inside the model's valid domain (pfields' is always inside).
    converged = np.abs(reference.img_from_cam(ref) - xy[front]).max(axis=1) < 1e-10
    converged &= cam.project(ref)[1]
    assert (_angle(rays[front], ref)[converged] < 1e-10).all()
