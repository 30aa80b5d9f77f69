"""The grid fast paths' error against the generic kernel: ``python benchmarks/fields_accuracy.py``.

Random cameras of every model with a grid fast path (wider than the tests draw them:
fields of view up to 0.99 of the model's limit, the unified model's ξ up to 3, the zenith
and the nadir in view, principal points off the image, pixel aspect ratios up to 16,
equirectangular focal lengths chosen independently, strong homographies; the radial lens
models with their typical parameters and images from 0.3 to 1.3 times their limit
radius), each
computed by ``perspective_field`` in float64 and float32 and by ``perspective_at`` (the
generic float64 kernel). Prints the worst up-vector angle and latitude difference per
model and dtype, and whether any validity mask differed.

``--cameras N`` per model (default 2500), ``--seed``.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import pfields as pf
from pfields.testing.assertions import _up_angle

#: The radial lens models (their float32 grid path computes in float32).
RADIAL_LENSES = ("brown_conrady", "kannala_brandt", "fov", "division", "eucm", "double_sphere")


def random_camera(model: str, rng: np.random.Generator) -> pf.Camera | None:
    camera = _random_camera(model, rng)
    if camera is not None and model != "equirectangular" and rng.random() < 0.3:
        # Unequal focal lengths (resized images), pixel aspect up to 16.
        aspect = math.exp(rng.uniform(-math.log(16), math.log(16)))
        if isinstance(camera, pf.Warped):
            base = camera.base
            assert isinstance(base, pf.Pinhole)
            return pf.Warped(
                base.replace(fy=base.fy * aspect), camera.homography, camera.width, camera.height
            )
        assert isinstance(camera, pf.IntrinsicCamera)
        camera = camera.replace(fy=camera.fy * aspect)
    return camera


def _random_camera(model: str, rng: np.random.Generator) -> pf.Camera | None:
    w, h = (int(v) for v in rng.integers(2, 80, 2))
    roll = rng.uniform(-math.pi, math.pi)
    pitch = rng.uniform(-math.pi / 2, math.pi / 2)
    if rng.random() < 0.2:
        pitch = float(rng.choice([math.pi / 2, -math.pi / 2, 0.0]))
    if model == "unified":
        xi = float(rng.choice([0.0, 1.0, rng.uniform(0, 3), rng.uniform(0.8, 1.2)]))
        vfov = rng.uniform(0.05, 0.99) * min(pf.UnifiedSpherical.max_vfov({"xi": xi}), 6.0)
        cx, cy = w * rng.uniform(0.2, 0.8), h * rng.uniform(0.2, 0.8)
        try:
            return pf.UnifiedSpherical.from_fov(
                w, h, vfov, xi=xi, roll=roll, pitch=pitch, cx=cx, cy=cy
            )
        except pf.InvalidInputError:
            return None
    if model == "equirectangular":
        return pf.Equirectangular(
            w,
            h,
            w / rng.uniform(0.3, 7),
            h / rng.uniform(0.3, 3.2),
            w * rng.uniform(-0.5, 1.5),
            h * rng.uniform(-0.2, 1.2),
            roll=roll,
            pitch=pitch,
        )
    if model in RADIAL_LENSES:
        cls = pf.cameras.MODELS[model]
        values = {
            p.name: rng.uniform(*p.typical)
            for p in cls.parameters
            if model != "brown_conrady" or p.name in ("k1", "k2")
        }
        cam = cls(
            w,
            h,
            1.0,
            1.0,
            w * rng.uniform(0.2, 0.8),
            h * rng.uniform(0.2, 0.8),
            roll=roll,
            pitch=pitch,
            **values,
        )
        edge = cam._edge_radius if math.isfinite(cam._edge_radius) else 2.0
        f = 0.5 * math.hypot(w, h) / (edge * rng.uniform(0.3, 1.3))
        return cam.replace(fx=f, fy=f)
    if model == "pinhole":
        cx, cy = w * rng.uniform(-0.5, 1.5), h * rng.uniform(-0.5, 1.5)
        return pf.Pinhole.from_fov(
            w, h, rng.uniform(0.05, 3.0), roll=roll, pitch=pitch, cx=cx, cy=cy
        )
    base = pf.Pinhole.from_fov(w, h, rng.uniform(0.05, 2.6), roll=roll, pitch=pitch)
    matrix = np.eye(3) + rng.normal(0, 0.2, (3, 3))
    matrix[2] = [*(rng.normal(0, 0.5, 2) / max(w, h)), 1.0]
    return pf.Warped(base, matrix, w, h)


def main(count: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    print(f"{count} random cameras per model, seed {seed}\n")
    print("| model | float64 up / latitude (rad) | float32 up / latitude (rad) | masks differ |")
    print("|---|---|---|---:|")
    for model in ("pinhole", "warped pinhole", "unified", "equirectangular", *RADIAL_LENSES):
        worst = {np.float64: [0.0, 0.0], np.float32: [0.0, 0.0]}
        differ = 0
        for _ in range(count):
            cam = random_camera(model, rng)
            if cam is None:
                continue
            reference = pf.perspective_at(cam, pf.conventions.pixel_centers(cam.width, cam.height))
            for dtype, errors in worst.items():
                field = pf.perspective_field(cam, dtype=dtype)
                if dtype is np.float32:  # a new camera's first small field is float64's
                    field = pf.perspective_field(cam, dtype=dtype)  # the table's (cameras.md)
                differ += int((field.valid != reference.valid).any())
                both = field.valid & reference.valid
                if both.any():
                    up = _up_angle(field.up[both].astype(np.float64), reference.up[both])
                    lat = np.abs(field.latitude[both] - reference.latitude[both])
                    errors[0] = max(errors[0], float(up.max()))
                    errors[1] = max(errors[1], float(lat.max()))
        d, s = worst[np.float64], worst[np.float32]
        print(f"| {model} | {d[0]:.1e} / {d[1]:.1e} | {s[0]:.1e} / {s[1]:.1e} | {differ} |")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cameras", type=int, default=2500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    main(args.cameras, args.seed)
