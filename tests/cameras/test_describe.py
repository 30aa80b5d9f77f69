"""pfields.cameras.describe: each model's declarations, checked against the model itself."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import pfields as pf
import pfields.interop  # registers the COLMAP, OpenCV and GeoCalib names
from pfields.cameras import MODELS, IntrinsicCamera, describe, describe_all
from pfields.cameras.description import register_names

INTRINSIC = [n for n, c in MODELS.items() if issubclass(c, IntrinsicCamera)]


def test_describe_all_is_every_registered_model_in_order():
    assert [d.model for d in describe_all()] == list(MODELS)


@pytest.mark.parametrize("name", INTRINSIC)
def test_the_parameters_are_the_models_fields(name):
    cls = MODELS[name]
    fields = [
        f.name for f in dataclasses.fields(cls) if f.init and f.name not in ("width", "height")
    ]
    d = describe(name)
    assert d.class_name == cls.__name__
    assert getattr(pf, d.class_name) is cls
    # the constructor's order: fx, fy, cx, cy, own parameters, roll, pitch
    assert [p.name for p in d.parameters] == fields


@pytest.mark.parametrize("name", INTRINSIC)
def test_defaults_are_what_a_camera_gets_and_domains_are_enforced(name):
    cls = MODELS[name]
    camera = cls.from_fov(64, 48, math.radians(60))
    for p in describe(name).parameters:
        if p.default is not None:
            assert getattr(camera, p.name) == p.default, p.name
        if p.name in ("fx", "fy", "cx", "cy"):
            continue
        for outside in (p.low - 1e-3 * max(1.0, abs(p.low)), p.high + 1e-3 * max(1.0, abs(p.high))):
            if math.isfinite(outside):
                with pytest.raises(pf.InvalidInputError, match=p.name):
                    camera.replace(**{p.name: outside})
    with pytest.raises(pf.InvalidInputError, match="fx"):
        camera.replace(fx=0.0)


def test_focal_and_principal_point_domains_in_words():
    d = {p.name: p for p in describe(pf.Pinhole.model).parameters}
    assert d["fx"].domain == f"(0, {pf.limits.FOCAL_LIMIT:g}]"
    assert str(f"{pf.limits.EXTENT_LIMIT:g}") in d["cx"].domain
    assert d["roll"].unit == d["pitch"].unit == "rad"


@pytest.mark.parametrize("name", INTRINSIC)
def test_the_estimate_set_is_what_calibrate_fits(name):
    # the independent route: run calibrate with its defaults and read what it fitted
    camera = MODELS[name].from_fov(48, 36, math.radians(70), roll=0.1, pitch=0.2)
    result = pf.calibrate(pf.perspective_field(camera), name, max_pixels=300)
    fitted = ["focal" if n == "log_focal" else n for n in result.parameter_names]
    d = describe(name)
    assert list(d.estimated) == fitted
    flags = {p.name: p.estimated for p in d.parameters}
    assert flags["fx"] == flags["fy"] == ("focal" in fitted)
    flagged = {n for n, e in flags.items() if e and n not in ("fx", "fy")}
    assert flagged == set(fitted) - {"focal"}


def test_a_model_without_focal_lengths_is_not_fitted():
    d = describe(pf.Warped.model)
    assert d.parameters == ()
    assert d.estimated == ()


def test_every_pycolmap_model_has_one_pfields_model():
    pycolmap = pytest.importorskip("pycolmap")
    listed: dict[str, str] = {}
    for d in describe_all():
        for colmap_name in d.names.get("COLMAP", ()):
            listed.setdefault(colmap_name, d.model)
    known = [m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"]
    assert set(known) <= set(listed)
    create = getattr(pycolmap.Camera, "create_from_model_id", None) or pycolmap.Camera.create
    for colmap_name in known:
        camera = create(1, getattr(pycolmap.CameraModelId, colmap_name), 50.0, 64, 48)
        if colmap_name == "EQUIRECTANGULAR":
            camera.params = [128.0, 64.0]
        converted = pf.interop.colmap.camera_from_colmap(camera)
        models = [d.model for d in describe_all() if colmap_name in d.names.get("COLMAP", ())]
        # read into the model that lists it (EUCM is also the unified model's COLMAP form)
        assert converted.model in models


def test_the_opencv_names_are_the_opencv_functions_that_project_alike():
    cv2 = pytest.importorskip("cv2")
    rays = np.array([[0.1, -0.2, 1.0], [-0.3, 0.25, 1.0], [0.0, 0.0, 1.0]])
    for d in describe_all():
        for module in d.names.get("OpenCV", ()):
            cls = MODELS[d.model]
            own = {p.name: 0.01 for p in cls.parameters}
            camera = cls.from_fov(64, 48, math.radians(60), **own)
            k, dist, fisheye = pf.interop.opencv.opencv_from_camera(camera)
            assert module == ("fisheye" if fisheye else "calib3d")
            zero = np.zeros(3)
            if fisheye:
                points, _ = cv2.fisheye.projectPoints(rays[None], zero, zero, k, dist)
            else:
                points, _ = cv2.projectPoints(rays, zero, zero, k, dist)
            expected = points.reshape(-1, 2) + 0.5  # OpenCV's pixel centres are integers
            xy, valid = camera.project(rays)
            assert valid.all()
            np.testing.assert_allclose(xy, expected, atol=1e-9, rtol=0)


def test_the_geocalib_names_convert_to_the_model():
    for d in describe_all():
        for geocalib_name in d.names.get("GeoCalib", ()):
            uses = pf.interop.geocalib.GEOCALIB_MODELS[geocalib_name]
            vector = [64, 48, 40.0, 40.0, 31.5, 23.5] + [0.02] * len(uses)
            camera = pf.interop.geocalib.camera_from_vector(vector, model=geocalib_name)
            assert camera.model == d.model
            assert pf.interop.geocalib.model_from_camera(camera) == geocalib_name
    listed = {n for d in describe_all() for n in d.names.get("GeoCalib", ())}
    assert listed == set(pf.interop.geocalib.GEOCALIB_MODELS)


def test_as_dict_is_json_ready():
    import json

    for d in describe_all():
        data = json.loads(json.dumps(d.as_dict(), allow_nan=False))
        assert data["model"] == d.model
        assert [p["name"] for p in data["parameters"]] == [p.name for p in d.parameters]


def test_bad_names_and_registrations_are_refused():
    with pytest.raises(pf.InvalidInputError, match="pinhole"):
        describe("no_such_model")
    with pytest.raises(pf.InvalidInputError):
        register_names("Tool", {"no_such_model": ("X",)})
    with pytest.raises(pf.InvalidTypeError):
        register_names("Tool", {pf.Pinhole.model: "PINHOLE"})  # a str, not a sequence
    with pytest.raises(pf.InvalidTypeError):
        register_names("", {})


def test_registered_names_show_and_can_be_replaced():
    try:
        register_names("Tool", {pf.Pinhole.model: ("P",)})
        assert describe(pf.Pinhole.model).names["Tool"] == ("P",)
        assert "Tool" not in describe(pf.UnifiedSpherical.model).names
    finally:
        register_names("Tool", {})
    assert "Tool" not in describe(pf.Pinhole.model).names
