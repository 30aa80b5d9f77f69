"""The laws every registered camera model obeys, as hypothesis checks.

Each ``check_*`` function draws cameras of one registered model with
[`cameras`][pfields.testing.cameras] and raises ``AssertionError`` (with hypothesis' shrunk
counter-example) when a law fails. pfields runs them for every model in
``pfields.cameras.MODELS`` (``tests/cameras/test_laws.py``), so a new model is tested
by being registered; a model defined elsewhere runs them with
[`check_model`][pfields.testing.laws.check_model].

Tolerances (float64): round trips 1e-8 of the image size in pixels and 1e-9 rad on rays;
fields: unit up vectors to 1e-12, independent of the kernel rays' lengths to 1e-12 (1e-9
by finite differences), the analytic and finite-difference routes to 1e-8 rad
(1e-6 through a homography), float32 to 2e-5 rad; exact transforms to 1e-9 rad and
resampling ones to [`equivariance_tolerance`][pfields.testing.equivariance_tolerance]; clean
calibration
to 1e-7 rad on the recovered field.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ..cameras import MODELS, Camera, IntrinsicCamera, Warped
from ..errors import InvalidInputError
from ..fields import perspective_at, perspective_field
from .assertions import assert_cameras_close, assert_equivariant, assert_fields_close
from .strategies import WARPED, cameras, crops, homographies

__all__ = [
    "LAWS",
    "check_calibration",
    "check_fields",
    "check_io",
    "check_model",
    "check_render",
    "check_reproject",
    "check_round_trips",
    "check_transforms",
]

#: Field-of-view range (radians) the laws draw: wide, and away from a model's rim.
_VFOV = (math.radians(20), 2.0)


def _strategy(model: str, **kwargs: Any) -> st.SearchStrategy[Camera]:
    if model not in MODELS:
        raise InvalidInputError(f"{model!r} is not a registered model; got {sorted(MODELS)}")
    name = WARPED if MODELS[model] is Warped else model
    kwargs.setdefault("vfov", _VFOV)
    return cameras(models=(name,), **kwargs)


def _run(test: Callable[[], None], max_examples: int | None) -> None:
    options: dict[str, Any] = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
    if max_examples is not None:
        options["max_examples"] = max_examples
    settings(**options)(test)()


def _require(condition: object, message: str) -> None:
    """Raise ``AssertionError(message)`` unless ``condition`` (also under ``python -O``)."""
    if not condition:
        raise AssertionError(message)


def _grid(camera: Camera, n: int = 9) -> np.ndarray:
    xs = np.linspace(0, camera.width, n)
    ys = np.linspace(0, camera.height, n)
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)


def _near_a_validity_edge(valid: np.ndarray) -> np.ndarray:
    """Pixels on the image's frame or with a 4-neighbour of the other validity.

    Finite differences look ``FINITE_DIFFERENCE_STEP`` beyond a pixel's ray, so the two
    field routes may differ only at the edge of the valid region (which may lie just
    outside the image, beyond its frame).
    """
    edge = np.zeros_like(valid)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    change_y = valid[1:] != valid[:-1]
    change_x = valid[:, 1:] != valid[:, :-1]
    edge[1:] |= change_y
    edge[:-1] |= change_y
    edge[:, 1:] |= change_x
    edge[:, :-1] |= change_x
    return edge


def check_round_trips(model: str, *, max_examples: int | None = None) -> None:
    """Pixels → rays → pixels and rays → pixels → rays agree where the model is valid.

    Rays are unit; every valid pixel's ray projects as valid, back to the pixel (to the
    representative nearest it, for periodic models) within 1e-8 of the image size; a ray
    inside the valid cone whose image lies in the image unprojects back to itself within
    1e-9 rad.
    """

    @given(cam=_strategy(model), ray=st.tuples(*[st.floats(-1, 1)] * 3))
    def law(cam: Camera, ray: tuple[float, float, float]) -> None:
        xy = _grid(cam)
        found, valid = cam.unproject(xy)
        rays = np.asarray(found, dtype=np.float64)
        norms = np.linalg.norm(rays[valid], axis=-1)
        np.testing.assert_allclose(norms, 1.0, atol=1e-14)
        with np.errstate(all="ignore"):
            x, y, back_valid = cam._project_near_c(
                xy[:, 0], xy[:, 1], rays[:, 0], rays[:, 1], rays[:, 2]
            )
        ok = valid & back_valid
        lost = xy[valid & ~back_valid]
        _require(not lost.size, f"the rays of valid pixels {lost[:3].tolist()} do not project back")
        size = max(cam.width, cam.height)
        np.testing.assert_allclose(x[ok], xy[ok, 0], atol=1e-8 * size)
        np.testing.assert_allclose(y[ok], xy[ok, 1], atol=1e-8 * size)

        s = np.asarray(ray, dtype=np.float64)
        if np.linalg.norm(s) < 1e-3:
            return
        s /= np.linalg.norm(s)
        # interior of the valid cone: the ray and small turns of it all project
        turned = np.array([s, s + 1e-6 * np.roll(s, 1), s - 1e-6 * np.roll(s, 1)])
        p, pv = cam.project(turned)
        inside = (0 <= p[0, 0] <= cam.width) and (0 <= p[0, 1] <= cam.height)
        if not (pv.all() and inside):
            return
        back, bv = cam.unproject(p[0])
        _require(bool(bv), f"pixel {p[0]} of a valid ray does not unproject")
        np.testing.assert_allclose(back, s, atol=1e-9)

    _run(law, max_examples)


def check_fields(model: str, *, max_examples: int | None = None) -> None:
    """The field's invariants, and its routes agreeing.

    Unit up vectors and ``|latitude| ≤ π/2`` where valid, NaN exactly where not;
    ``perspective_at`` at the pixel centres equals ``perspective_field``; the analytic
    route (if the model has one) equals finite differences; float32 equals float64; the
    field does not depend on the lengths of the model's kernel rays.
    """

    @given(cam=_strategy(model, max_size=24))
    def law(cam: Camera) -> None:
        field = perspective_field(cam)
        _require(field.shape == (cam.height, cam.width), f"field of shape {field.shape} for {cam}")
        v = field.valid
        np.testing.assert_allclose(np.linalg.norm(field.up[v], axis=-1), 1.0, atol=1e-12)
        _require((np.abs(field.latitude[v]) <= math.pi / 2).all(), "|latitude| > π/2 where valid")
        _require(
            np.isnan(field.up[~v]).all() and np.isnan(field.latitude[~v]).all(),
            "invalid pixels must hold NaN",
        )
        _require(
            np.isfinite(field.up[v]).all() and np.isfinite(field.latitude[v]).all(),
            "valid pixels must be finite",
        )
        xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        at = perspective_at(cam, np.stack([xs, ys], axis=-1))
        assert_fields_close(at, field, up_atol=1e-12, latitude_atol=1e-12)
        fd = perspective_field(cam, method="finite_difference")
        both = field.valid & fd.valid
        differ = field.valid != fd.valid
        _require(
            not (differ & ~_near_a_validity_edge(field.valid)).any(),
            "the two routes disagree on validity away from the edge of the valid region",
        )
        atol = 1e-6 if isinstance(cam, Warped) else 1e-8
        assert_fields_close(field, fd, up_atol=atol, latitude_atol=1e-12, valid=both)
        single = perspective_field(cam, dtype=np.float32)
        both = field.valid & single.valid
        assert_fields_close(single, field, up_atol=2e-5, latitude_atol=2e-5, valid=both)
        _check_ray_length_free(cam)

    _run(law, max_examples)


def _check_ray_length_free(cam: Camera) -> None:
    """The field's kernel depends on the directions of the model's rays, not their lengths.

    ``_unproject_c`` promises rays unit only to its conditioning (e.g. 6e-8 off for the FOV
    model as ``ω → 0``); the field normalises them. A camera of the same model whose rays
    are scaled by ``1 ± 0.5`` per pixel has the same field, with the same validity: to
    1e-12 rad on the analytic route, to 1e-9 rad by finite differences (which divide the
    rays' rounding by the step).
    """

    class Scaled(type(cam)):  # type: ignore[misc]
        def _unproject_c(self, x: Any, y: Any) -> Any:
            rx, ry, rz, ok = super()._unproject_c(x, y)
            k = 1.0 + 0.5 * np.sin(3.0 * x + 5.0 * y)
            return k * rx, k * ry, k * rz, ok

    scaled = Scaled(*(getattr(cam, f.name) for f in dataclasses.fields(cam)))  # type: ignore[arg-type]
    xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    xy = np.stack([xs, ys], axis=-1)
    for method in ("closed_form", "finite_difference") if cam._has_differential else ("auto",):
        want = perspective_at(cam, xy, method=method)
        got = perspective_at(scaled, xy, method=method)
        _require(
            np.array_equal(got.valid, want.valid),
            f"rays scaled per pixel change the validity of the {method} field of {cam}",
        )
        # finite differences divide the rays' rounding by the step (1e-5): 1e-9 rad there
        atol = 1e-12 if method == "closed_form" else 1e-9
        assert_fields_close(got, want, up_atol=atol, latitude_atol=1e-12)


def check_transforms(model: str, *, max_examples: int | None = None) -> None:
    """Every transform moves the camera with the field; crops and resizes keep the model.

    Crops, flips and quarter turns reproduce the transformed camera's field exactly;
    resizes, rotations and homographies to the interpolation bound
    ([`assert_equivariant`][pfields.testing.assert_equivariant]). A camera with focal lengths and a
    principal point stays in its model under crops and resizes, and under flips and
    quarter turns when it declares those symmetries.
    """
    from ..transforms import Crop, HFlip, Homography, Resize, Rot90, Rotate, Transform, VFlip

    @given(cam=_strategy(model, min_size=4, max_size=24), data=st.data())
    def law(cam: Camera, data: st.DataObject) -> None:
        box = data.draw(crops(cam.width, cam.height))
        size = data.draw(st.tuples(st.integers(2, 32), st.integers(2, 32)))
        k = data.draw(st.integers(1, 3))
        angle = data.draw(st.floats(-math.pi, math.pi))
        h = data.draw(homographies(cam.width, cam.height, strength=0.15))
        every: list[Transform] = [Crop(*box), HFlip(), VFlip(), Rot90(k), Resize(*size)]
        every += [Rotate(angle), Homography(h, cam.width, cam.height)]
        for t in every:
            assert_equivariant(t, cam)
        if isinstance(cam, IntrinsicCamera):
            kept: list[Transform] = [Crop(*box), Resize(*size)]
            if cam.mirror_symmetric:
                kept += [HFlip(), VFlip()]
            if cam.quarter_turn_symmetric:
                kept.append(Rot90(k))
            for step in kept:
                out = step.camera(cam)
                _require(type(out) is type(cam), f"{step} made a {type(out).__name__}")

    _run(law, max_examples)


def check_io(model: str, *, max_examples: int | None = None) -> None:
    """A field saved with its camera loads back equal, camera included."""
    from ..cameras import camera_from_dict, dict_from_camera
    from ..io import load_camera, load_field, save_field

    @given(cam=_strategy(model, max_size=12))
    def law(cam: Camera) -> None:
        _require(camera_from_dict(dict_from_camera(cam)) == cam, f"{cam} does not survive a dict")
        field = perspective_field(cam)
        with tempfile.TemporaryDirectory() as folder:
            path = save_field(Path(folder) / "f.npz", field, camera=cam)
            _require(load_camera(path) == cam, f"{cam} does not survive a field file")
            assert_fields_close(load_field(path), field, up_atol=0, latitude_atol=0)

    _run(law, max_examples)


def check_calibration(model: str, *, max_examples: int | None = None) -> None:
    """[`pfields.calibrate`][pfields.calibrate] recovers the camera from its clean field.

    The recovered camera's field equals the field to 1e-7 rad; its parameters equal the
    camera's (to 1e-7 rad and 1e-6 of the size) for models without gauge freedoms. The
    cameras have the own parameters that calibration does not estimate by default
    (``Parameter.estimated``) at their defaults, where calibration holds them.
    """
    from ..calibration import calibrate

    held = {
        p.name: (p.default, p.default)
        for p in getattr(MODELS.get(model), "parameters", ())
        if not p.estimated
    }

    @given(
        cam=_strategy(
            model, min_size=16, max_size=32, vfov=(math.radians(40), 2.0), parameters=held
        )
    )
    def law(cam: Camera) -> None:
        if not isinstance(cam, IntrinsicCamera):
            raise AssertionError(f"{model} cannot be calibrated")
        field = perspective_field(cam)
        res = calibrate(field, model=model)
        _require(res.success, res.message)
        if res.camera is None:
            raise AssertionError(f"no camera: {res.message}")
        assert_fields_close(perspective_field(res.camera), field, up_atol=1e-7, latitude_atol=1e-7)
        if not cam.gauge_parameters:
            size = max(cam.width, cam.height)
            assert_cameras_close(
                res.camera, cam, angle_atol=1e-7, pixel_atol=1e-6 * size, rtol=1e-6
            )

    _run(law, max_examples)


def check_render(model: str, *, max_examples: int | None = None) -> None:
    """A rendered view is valid exactly where the camera's field is (its model unprojects)."""
    from ..panorama import render, synthetic_panorama

    pano = synthetic_panorama(64, 32)

    @given(cam=_strategy(model, max_size=16), yaw=st.floats(-math.pi, math.pi))
    def law(cam: Camera, yaw: float) -> None:
        view = render(pano, cam, yaw=yaw)
        _require(
            view.image.shape == (cam.height, cam.width, 3), f"view of shape {view.image.shape}"
        )
        xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        _, valid = cam.unproject(np.stack([xs, ys], axis=-1))
        np.testing.assert_array_equal(view.valid, valid)
        _require((view.image[~view.valid] == 0).all(), "unseen pixels must hold 0")

    _run(law, max_examples)


def check_reproject(model: str, *, max_examples: int | None = None) -> None:
    """Reprojection: to the same camera is the identity, there and back is too, upright is level.

        ``reproject_maps(cam, cam)`` samples every pixel's own centre (float32 maps: 1e-4 px)
        and is valid exactly where the camera unprojects; ``reproject_points`` from ``cam`` to
        ``upright(cam)`` and back returns every point it maps (those landing in the image
    always map back) within 1e-6 px, or a pixel of the same ray (1e-9) where the image
    repeats; the uprighted image's
        field is the field of the camera with roll and pitch 0: the latitude at the target
        pixel is the source's (1e-9 rad) and the up vector is the source's pushed through the
        map's Jacobian (central differences, 1e-6 rad; where the differences of two steps
    agree and within 170° of the optical axis).
    """
    from ..panorama import reproject_maps, reproject_points, upright

    @given(cam=_strategy(model, max_size=16))
    def law(cam: Camera) -> None:
        maps = reproject_maps(cam, cam)
        xs, ys = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
        centres = np.stack([xs, ys], axis=-1)
        _, valid = cam.unproject(centres)
        np.testing.assert_array_equal(maps.valid, valid)
        np.testing.assert_allclose(maps.map_x[valid], xs[valid], atol=1e-4)
        np.testing.assert_allclose(maps.map_y[valid], ys[valid], atol=1e-4)

        level = upright(cam)
        _require(level.roll == 0.0 and level.pitch == 0.0, "upright keeps roll or pitch")
        q = _grid(cam, 7)
        p, ok = reproject_points(q, cam, level)
        back, ok_back = reproject_points(p, level, cam)
        # Inside the target image a projected ray unprojects (as in check_round_trips).
        with np.errstate(invalid="ignore"):
            seen = ok & (p[:, 0] >= 0) & (p[:, 0] <= cam.width)
            seen &= (p[:, 1] >= 0) & (p[:, 1] <= cam.height)
        _require(ok_back[seen].all(), "a reprojected point in the image does not reproject back")
        there_and_back = ok & ok_back
        # A camera whose image repeats (an equirectangular one narrower than 2π fx) has
        # several pixels of a ray: the way back may land on another; it is the same ray.
        moved = there_and_back & (np.abs(back - q).max(axis=-1, initial=0.0) > 1e-6)
        if moved.any():
            there, _ = cam.unproject(q[moved])
            again, _ = cam.unproject(back[moved])
            np.testing.assert_allclose(again, there, atol=1e-9)

        # The map's Jacobian by central differences at steps h and 2h (error ~h², rounding
        # ~1e-16·size/h); only where the two agree (no seam, no singular line in between).
        h = 1e-5 * max(cam.width, cam.height)
        steps = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        jacobians, moved_ok = [], ok
        for step in (h, 2 * h):
            moved, inside = reproject_points(q[:, None, :] + step * steps, cam, level)
            moved_ok = moved_ok & inside.all(axis=1)
            jx = (moved[:, 0] - moved[:, 1]) / (2 * step)  # dF/dx, (N, 2)
            jy = (moved[:, 2] - moved[:, 3]) / (2 * step)
            jacobians.append(np.concatenate([jx, jy], axis=1))
        scale = np.linalg.norm(jacobians[0], axis=1)
        with np.errstate(invalid="ignore"):
            smooth = np.linalg.norm(jacobians[1] - jacobians[0], axis=1) <= 1e-7 * scale
        source = perspective_at(cam, q)
        target = perspective_at(level, np.where(ok[:, None], p, 0.0))
        both = ok & source.valid & target.valid
        np.testing.assert_allclose(target.latitude[both], source.latitude[both], atol=1e-9)
        # Off the backward axis (within 170° of +z), where fields by finite differences of
        # a fisheye's projection lose digits (its image is a circle there).
        rays, _ = cam.unproject(q)
        with np.errstate(invalid="ignore"):
            front = rays[:, 2] > math.cos(math.radians(170))
        use = both & moved_ok & smooth & front
        j = jacobians[0]
        pushed = j[:, 0:2] * source.up[:, :1] + j[:, 2:4] * source.up[:, 1:]
        pushed /= np.linalg.norm(pushed, axis=-1, keepdims=True)
        cross = pushed[use, 0] * target.up[use, 1] - pushed[use, 1] * target.up[use, 0]
        dot = np.sum(pushed[use] * target.up[use], axis=-1)
        np.testing.assert_allclose(np.arctan2(cross, dot), 0.0, atol=1e-6)

    _run(law, max_examples)


#: Every law, by name.
LAWS: dict[str, Callable[..., None]] = {
    "round_trips": check_round_trips,
    "fields": check_fields,
    "transforms": check_transforms,
    "io": check_io,
    "calibration": check_calibration,
    "render": check_render,
    "reproject": check_reproject,
}


def check_model(model: str, *, max_examples: int | None = None) -> None:
    """Run every law for a registered model (calibration only if the model is calibratable)."""
    for name, law in LAWS.items():
        if name == "calibration" and not issubclass(MODELS[model], IntrinsicCamera):
            continue
        law(model, max_examples=max_examples)
