"""Calibration benchmark: accuracy against the Cramér–Rao bound, honest uncertainty, speed.

1. Clean fields: random pinhole cameras at 320×320 (roll U[−45°, 45°], pitch U[−80°, 80°],
   vfov U[30°, 120°], principal point offset U[−0.3, 0.3] of the size), float64: worst
   errors and time per calibration; also the unified and equirectangular models.
2. Speed with every pixel (issue 15): noisy 320² and 1280² fields, the default grid and
   ``max_pixels=None``, beside scipy's ``least_squares`` (trf, the 0.1 solver) on the same
   residuals from the same start, and the floor (one residual + Jacobian evaluation).
3. The protocol (issue 18): 160×120 cameras (roll, pitch U[−45°, 45°], vfov U[30°, 120°],
   principal point offset U[−0.3, 0.3]), ``perturb_field`` noise of 2° smooth over σ = 4 px
   with its 1 % white floor and 5 % outliers. The Cramér–Rao bound of each camera for that
   noise (its exact stationary covariance; the outliers left out, which makes the bound a
   little optimistic); efficiency ``√mean((error/√CRLB)²)`` per parameter; medians; the
   worst error in units of its camera's bound; cameras with and without the horizon.
4. Coverage of the reported standard errors (1σ, 2σ) on white noise, smooth noise of two
   correlation lengths, the outlier mix and every pixel — beside the independent-residual
   formula of pfields 0.1.
5. Priors: a principal-point prior at the image centre (σ = 0.1 of the size; and an
   over-weighted σ = 0.02) on the protocol.
6. Many images: 10 frames of one camera (same intrinsics, own roll and pitch, the
   protocol's noise), ``calibrate_many`` against each frame alone; time against frames.
7. Cropped cameras: the centred variant's bias against the default.
8. Lens models (issue 13): the cameras of the clean lens tests at the protocol's size and
   noise; how well each distortion parameter is identified, its standard error and how
   often the fit calls it significant.

9. The zoo (issue 25, ``--zoo``): a clean 320×240 field of every model, every nonzero
   parameter estimated; time as a multiple of the pinhole's, the two taking turns (best of
   ``--repeat`` each; wall-clock and CPU time), and the errors (roll, pitch in degrees;
   focal, principal point relative; own parameters absolute).

Run: ``python benchmarks/calibrate.py [--count 200] [--seed 0] [--picture PATH]``, or
``--zoo`` for the zoo's table alone. The picture is the error against the predicted
standard error (docs/gallery).

OpenBLAS threads are set to 1 unless ``OPENBLAS_NUM_THREADS`` is already set.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import scipy
from scipy.linalg import toeplitz
from scipy.optimize import least_squares

import pfields as pf
from pfields.calibration import calibrate, calibrate_many, perturb_field, solver
from pfields.calibration.noise import noise_correlation
from pfields.calibration.pinhole import PinholeCalibration, pinhole_residuals
from pfields.calibration.prepare import best_starts, prepare, solve_image
from pfields.calibration.problem import Problem, Samples
from pfields.calibration.result import standard_errors
from pfields.calibration.uncertainty import independent_covariance
from pfields.cameras import centered_vfov

sys.path.insert(0, str(Path(__file__).parent))
from _common import callgrind_parts

SIZE = 320
PROTOCOL = (160, 120)  # W, H
SIGMA, NOISE_DEG, WHITE, OUTLIERS = 4.0, 2.0, 0.01, 0.05
NAMES = ("roll", "pitch", "vfov", "cx", "cy")


def random_pinholes(
    count: int, rng: np.random.Generator, size: tuple[int, int] = (SIZE, SIZE), pitch: float = 80
) -> list[pf.Pinhole]:
    w, h = size
    return [
        pf.Pinhole.from_degrees(
            w,
            h,
            vfov_deg=rng.uniform(30, 120),
            roll_deg=rng.uniform(-45, 45),
            pitch_deg=rng.uniform(-pitch, pitch),
            cx=w / 2 + rng.uniform(-0.3, 0.3) * w,
            cy=h / 2 + rng.uniform(-0.3, 0.3) * h,
        )
        for _ in range(count)
    ]


def signed_errors(est: pf.Camera | None, cam: pf.Camera) -> np.ndarray:
    """Δroll, Δpitch, Δvfov (radians), Δcx, Δcy (pixels)."""
    if est is None:
        return np.full(5, np.inf)
    return np.array(
        [
            math.remainder(est.roll - cam.roll, 2 * math.pi),
            est.pitch - cam.pitch,
            centered_vfov(est) - centered_vfov(cam),
            est.cx - cam.cx,  # type: ignore[attr-defined]
            est.cy - cam.cy,  # type: ignore[attr-defined]
        ]
    )


def relative(errors: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """|errors| in degrees (angles) and relative to the size (cx / W, cy / H)."""
    out = np.abs(errors).astype(float)
    out[..., :3] = np.degrees(out[..., :3])
    out[..., 3] /= size[0]
    out[..., 4] /= size[1]
    return out


def header(title: str) -> None:
    print(f"\n## {title}\n")


def row(cells: list[str]) -> None:
    print("| " + " | ".join(cells) + " |")


def fmt(x: float) -> str:
    return f"{x:.3g}"


def ms(times: list[float]) -> str:
    return f"{1000 * float(np.median(times)):.1f}"


# -- 1. clean fields ------------------------------------------------------------------------


def study_clean(cams: list[pf.Pinhole]) -> None:
    header(f"1. Clean fields: {len(cams)} pinhole cameras, {SIZE}×{SIZE}, float64")
    row(["model", "cameras", "worst roll °", "pitch °", "vfov °", "cx /W", "cy /H", "median ms"])
    row(["---"] * 8)
    e, times, fail = [], [], 0
    for cam in cams:
        field = pf.perspective_field(cam)
        t = time.perf_counter()
        res = calibrate(field)
        times.append(time.perf_counter() - t)
        fail += not res.success
        e.append(relative(signed_errors(res.camera, cam), (SIZE, SIZE)))
    worst = np.max(e, axis=0)
    t_ms = np.array(times) * 1000
    spread = f"{np.median(t_ms):.1f} (p90 {np.percentile(t_ms, 90):.1f}, max {t_ms.max():.1f})"
    row(["pinhole", str(len(cams)), *map(fmt, worst), spread])
    rng = np.random.default_rng(1)
    for model in ("unified", "equirectangular"):
        e, times = [], []
        for cam0 in cams[:20]:
            if model == "unified":
                cam: pf.Camera = pf.UnifiedSpherical.from_fov(
                    SIZE,
                    SIZE,
                    centered_vfov(cam0),
                    xi=float(rng.uniform(0, 1.2)),
                    roll=cam0.roll,
                    pitch=cam0.pitch,
                    cx=cam0.cx,
                    cy=cam0.cy,
                )
            else:
                f = SIZE / centered_vfov(cam0)
                cam = pf.Equirectangular(
                    SIZE, SIZE, f, f, SIZE / 2, cam0.cy, roll=cam0.roll, pitch=cam0.pitch
                )
            field = pf.perspective_field(cam)
            t = time.perf_counter()
            res = calibrate(field, model=model)
            times.append(time.perf_counter() - t)
            fail += not res.success
            e.append(relative(signed_errors(res.camera, cam), (SIZE, SIZE)))
        row([model, "20", *map(fmt, np.max(e, axis=0)), ms(times)])
    print(f"\nfailures: {fail}")


# -- 2. speed with every pixel ----------------------------------------------------------------


def _best_of(fn: Callable[[], object], repeat: int) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def speed_case(field: pf.PerspectiveField, max_pixels: int | None, repeat: int) -> list[str]:
    """pfields' whole call; the same start with scipy's solver instead; one evaluation."""
    res = calibrate(field, max_pixels=max_pixels)
    ours = _best_of(lambda: calibrate(field, max_pixels=max_pixels), repeat)
    setup = prepare(
        field,
        "pinhole",
        estimate=None,
        estimate_principal_point=True,
        separate_focals=False,
        weights=None,
        mask=None,
        loss="cauchy",
        loss_scale=math.radians(3),
        initial=None,
        max_pixels=max_pixels,
        up_weight=0.5,
        max_iterations=200,
        priors=None,
    )
    problem, samples = setup.problem, setup.samples

    def residuals(t: np.ndarray) -> np.ndarray:
        return pinhole_residuals(problem, samples, t)[0]

    def jacobian(t: np.ndarray) -> np.ndarray:
        jac = pinhole_residuals(problem, samples, t, jacobian=True)[1]
        assert jac is not None
        return jac

    def peer() -> object:
        start = best_starts(setup)[0]
        return least_squares(
            residuals,
            start,
            jac=jacobian,
            method="trf",
            loss="cauchy",
            f_scale=math.radians(3),
            x_scale="jac",
            ftol=1e-10,
            xtol=1e-10,
            gtol=1e-10,
        )

    theirs = _best_of(peer, max(1, repeat // 2))
    reference = problem.camera(peer().x)  # type: ignore[attr-defined]
    start = best_starts(setup)[0]
    floor = _best_of(lambda: jacobian(start), repeat)
    delta = np.abs(signed_errors(res.camera, reference))
    se = np.array([res.stderr[k] for k in NAMES])
    exact = bool(se.max() < 1e-9)
    agreement = f"|Δ| ≤ {delta.max():.0e}" if exact else f"{(delta / se).max():.1e} σ"
    return [
        str(samples.count),
        f"{1000 * ours:.1f}",
        f"{1000 * theirs:.1f}",
        f"{1000 * floor:.2f}",
        str(res.nfev),
        agreement,
    ]


def study_speed(repeat: int) -> None:
    header("2. Speed: the default grid and every pixel (best of the repeats, ms)")
    print(
        "pfields: the whole call (start, solve, covariance, diagnostics); scipy: the same "
        "start, then scipy's trf (the 0.1 solver) on the same residuals, no covariance; "
        "floor: one residual + Jacobian evaluation.\n"
    )
    row(
        [
            "field",
            "pixels",
            "pfields",
            "start + scipy trf",
            "floor",
            "evaluations",
            "max |Δ| / stderr",
        ]
    )
    row(["---"] * 7)
    for size in (320, 1280):
        cam = pf.Pinhole.from_degrees(
            size, size, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=0.45 * size, cy=0.55 * size
        )
        clean = pf.perspective_field(cam)
        noisy = perturb_field(clean, 0, sigma_px=size / 40)
        for name, field in (("clean", clean), ("noisy", noisy)):
            for max_pixels in (4096, None):
                row([f"{size}² {name}", *speed_case(field, max_pixels, repeat)])


# -- 3. the protocol and its bound ------------------------------------------------------------


class Bound:
    """The Cramér–Rao bound of the protocol's noise for pinhole cameras of one size.

    The noise of each channel (up angle, latitude) has the stationary covariance
    ``s² [(1 − f) K_y ⊗ K_x + f I]`` with ``K`` the Toeplitz matrices of
    ``noise_correlation``; their eigenvectors diagonalise it, so the Fisher information
    ``Σ_c J_cᵀ C⁻¹ J_c`` over every pixel costs two small matrix products per parameter.
    """

    def __init__(self, size: tuple[int, int], sigma: float, noise: float, white: float) -> None:
        w, h = size
        self.size = size
        self.noise, self.white = noise, white
        lx, self.ux = np.linalg.eigh(toeplitz(noise_correlation(sigma, w)))
        ly, self.uy = np.linalg.eigh(toeplitz(noise_correlation(sigma, h)))
        self.spectrum = noise**2 * (
            (1 - white) * np.outer(np.clip(ly, 0, None), np.clip(lx, 0, None)) + white
        )
        xs, ys = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        self.xy = np.stack([xs.ravel(), ys.ravel()], axis=1)

    def variances(self, cam: pf.Pinhole) -> np.ndarray:
        """CRLB of roll, pitch, vfov (radians²), cx, cy (pixels²)."""
        w, h = self.size
        problem = Problem(pf.Pinhole, w, h, False, True, True, w / 2, h / 2)
        field = pf.perspective_at(cam, self.xy)
        one = np.ones(len(self.xy))
        samples = Samples(
            self.xy, field.up.astype(float), field.latitude.astype(float), one, one, one
        )
        theta = problem.pack_camera(cam)
        _, jac = pinhole_residuals(problem, samples, theta, jacobian=True)
        assert jac is not None
        n = w * h
        fisher = np.zeros((5, 5))
        for c in range(2):
            images = jac[c * n : (c + 1) * n].T.reshape(5, h, w)
            rotated = self.uy.T @ images @ self.ux
            fisher += np.einsum("pij,qij->pq", rotated / self.spectrum, rotated)
        cov = np.linalg.inv(fisher)
        grad = PinholeCalibration().vfov_gradient(problem, theta)
        return np.array([cov[0, 0], cov[1, 1], grad @ cov @ grad, cov[3, 3], cov[4, 4]])


def protocol_fields(cams: list[pf.Pinhole], seed: int, **noise: float) -> list[pf.PerspectiveField]:
    options = {"sigma_px": SIGMA, "noise_deg": NOISE_DEG, "outlier_fraction": OUTLIERS}
    options.update(noise)
    return [
        perturb_field(pf.perspective_field(c), np.random.default_rng(seed + 1000 + i), **options)
        for i, c in enumerate(cams)
    ]


def run(
    fields: list[pf.PerspectiveField], **kwargs: object
) -> tuple[list[pf.CalibrationResult], list[float]]:
    out, times = [], []
    for field in fields:
        t = time.perf_counter()
        out.append(calibrate(field, **kwargs))  # type: ignore[arg-type]
        times.append(time.perf_counter() - t)
    return out, times


def sees_horizon(cam: pf.Pinhole) -> bool:
    lat = pf.perspective_field(cam).latitude
    return bool(lat.min() < 0 < lat.max())


def study_protocol(cams: list[pf.Pinhole], bound: np.ndarray, seed: int) -> dict[str, object]:
    w, h = PROTOCOL
    header(
        f"3. The protocol: {len(cams)} cameras {w}×{h}, {NOISE_DEG:g}° noise smooth over "
        f"σ = {SIGMA:g} px (+{100 * WHITE:g} % white), {100 * OUTLIERS:g} % outliers"
    )
    fields = protocol_fields(cams, seed)
    rms_bound = np.sqrt(bound)
    variants = {
        "default": {},
        "every pixel": {"max_pixels": None},
        "loss='huber'": {"loss": "huber"},
        "pp prior (σ = 0.1 size)": {"priors": {"cx": (w / 2, 0.1 * w), "cy": (h / 2, 0.1 * h)}},
    }
    results = {}
    print(
        "Efficiency √mean((error / √CRLB)²) (1 = the bound); in brackets RMS error / RMS √CRLB.\n"
    )
    row(["variant", *NAMES, "worst roll / √CRLB", "worst pitch / √CRLB", "median ms"])
    row(["---"] * 9)
    for name, kwargs in variants.items():
        res, times = run(fields, **kwargs)
        err = np.array([signed_errors(r.camera, c) for r, c in zip(res, cams, strict=True)])
        z = np.abs(err) / rms_bound
        eff = np.sqrt((z**2).mean(axis=0))
        ratio = np.sqrt((err**2).mean(axis=0) / bound.mean(axis=0))
        cells = [f"{e:.3f} ({r:.2f})" for e, r in zip(eff, ratio, strict=True)]
        row([name, *cells, f"{z[:, 0].max():.2f}", f"{z[:, 1].max():.2f}", ms(times)])
        results[name] = (res, err)
    print("\nMedian errors (°, and of the size):\n")
    row(["variant", *NAMES])
    row(["---"] * 6)
    for name, (_, err) in results.items():
        row([name, *map(fmt, np.median(relative(err, PROTOCOL), axis=0))])
    row(
        [
            "efficient: 0.674 √CRLB",
            *map(fmt, 0.674 * np.median(relative(np.sqrt(bound), PROTOCOL), axis=0)),
        ]
    )
    horizon = np.array([sees_horizon(c) for c in cams])
    print("\nThe bound by view (median √CRLB):\n")
    row(["view", "cameras", *NAMES])
    row(["---"] * 7)
    for label, sel in (("horizon in the image", horizon), ("horizon outside", ~horizon)):
        row(
            [
                label,
                str(int(sel.sum())),
                *map(fmt, np.median(relative(np.sqrt(bound[sel]), PROTOCOL), axis=0)),
            ]
        )
    ratio = np.median(np.sqrt(bound[~horizon]), axis=0) / np.median(np.sqrt(bound[horizon]), axis=0)
    row(["ratio", "", *map(fmt, ratio)])
    return {"default": results["default"], "horizon": horizon}


# -- 4. coverage ------------------------------------------------------------------------------


def coverage(
    fields: list[pf.PerspectiveField], cams: list[pf.Pinhole], max_pixels: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """|error| / stderr per camera and parameter: the sandwich's and the independent formula's."""
    zs, zi = [], []
    for field, cam in zip(fields, cams, strict=True):
        setup = prepare(
            field,
            "pinhole",
            estimate=None,
            estimate_principal_point=True,
            separate_focals=False,
            weights=None,
            mask=None,
            loss="cauchy",
            loss_scale=math.radians(3),
            initial=None,
            max_pixels=max_pixels,
            up_weight=0.5,
            max_iterations=200,
            priors=None,
        )
        starts = best_starts(setup)
        fitted = solve_image(setup, starts)[1] if starts else None
        if fitted is None:
            continue
        err = np.abs(signed_errors(setup.problem.camera(fitted.theta), cam))
        se = standard_errors(
            setup.plugin, setup.problem, fitted.theta, fitted.uncertainty.covariance
        )
        iid = independent_covariance(
            fitted.uncertainty.hessian, fitted.point.data_cost, 2 * setup.samples.count
        )
        si = standard_errors(setup.plugin, setup.problem, fitted.theta, iid)
        zs.append(err / np.array([se[n] for n in NAMES]))
        zi.append(err / np.array([si[n] for n in NAMES]))
    return np.array(zs), np.array(zi)


def study_coverage(cams: list[pf.Pinhole], seed: int) -> None:
    header(f"4. Coverage of the standard errors: {len(cams)} cameras of the protocol")
    print(
        "Fraction of errors within 1σ / 2σ of the reported standard error (68 % / 95 % expected).\n"
    )
    row(["noise", "pixels", *[f"{n} 1σ / 2σ" for n in NAMES], "0.1 formula, pooled"])
    row(["---"] * 8)
    cases = [
        ("white 2°", {"sigma_px": 0.0, "outlier_fraction": 0.0}, 4096),
        ("smooth σ = 2 px", {"sigma_px": 2.0, "outlier_fraction": 0.0}, 4096),
        ("smooth σ = 4 px", {"outlier_fraction": 0.0}, 4096),
        ("smooth σ = 8 px", {"sigma_px": 8.0, "outlier_fraction": 0.0}, 4096),
        ("σ = 4 px + 5 % outliers", {}, 4096),
        ("σ = 4 px + 5 % outliers", {}, None),
    ]
    for label, noise, max_pixels in cases:
        fields = protocol_fields(cams, seed + 17, **noise)
        z, zi = coverage(fields, cams, max_pixels)
        cells = [f"{(z[:, k] < 1).mean():.2f} / {(z[:, k] < 2).mean():.2f}" for k in range(5)]
        pooled = f"{(zi < 1).mean():.2f} / {(zi < 2).mean():.2f}"
        row([label, "every" if max_pixels is None else "≤ 4096", *cells, pooled])


# -- 5. priors --------------------------------------------------------------------------------


def study_priors(cams: list[pf.Pinhole], bound: np.ndarray, seed: int) -> None:
    w, h = PROTOCOL
    header("5. A principal-point prior on the protocol (mean: the image centre)")
    fields = protocol_fields(cams, seed)
    row(
        [
            "prior",
            "median roll °",
            "pitch °",
            "cy /H",
            "worst roll °",
            "worst pitch °",
            "worst cy /H",
            "worst roll / √CRLB",
            "worst pitch / √CRLB",
        ]
    )
    row(["---"] * 9)
    for label, fraction in (
        ("none", None),
        ("σ = 0.1 of the size", 0.1),
        ("σ = 0.02 (over-weighted)", 0.02),
    ):
        priors = (
            None if fraction is None else {"cx": (w / 2, fraction * w), "cy": (h / 2, fraction * h)}
        )
        res, _ = run(fields, priors=priors)
        err = np.array([signed_errors(r.camera, c) for r, c in zip(res, cams, strict=True)])
        rel = relative(err, PROTOCOL)
        z = np.abs(err) / np.sqrt(bound)
        row(
            [
                label,
                fmt(np.median(rel[:, 0])),
                fmt(np.median(rel[:, 1])),
                fmt(np.median(rel[:, 4])),
                fmt(rel[:, 0].max()),
                fmt(rel[:, 1].max()),
                fmt(rel[:, 4].max()),
                f"{z[:, 0].max():.2f}",
                f"{z[:, 1].max():.2f}",
            ]
        )


# -- 6. many images ---------------------------------------------------------------------------


def frames(trial: int, count: int) -> tuple[list[pf.Pinhole], list[pf.PerspectiveField]]:
    w, h = PROTOCOL
    rng = np.random.default_rng(500 + trial)
    vfov = rng.uniform(30, 120)
    cx, cy = w / 2 + rng.uniform(-0.3, 0.3) * w, h / 2 + rng.uniform(-0.3, 0.3) * h
    cams = [
        pf.Pinhole.from_degrees(
            w,
            h,
            vfov_deg=vfov,
            roll_deg=rng.uniform(-45, 45),
            pitch_deg=rng.uniform(-45, 45),
            cx=cx,
            cy=cy,
        )
        for _ in range(count)
    ]
    fields = [perturb_field(pf.perspective_field(c), rng, sigma_px=SIGMA) for c in cams]
    return cams, fields


def study_many(trials: int) -> None:
    header(f"6. Many images: {trials} cameras × 10 frames of the protocol")
    single, joint, z, times = [], [], [], []
    for t in range(trials):
        cams, fields = frames(t, 10)
        for r, c in zip(run(fields)[0], cams, strict=True):
            single.append(signed_errors(r.camera, c)[2:])
        res = calibrate_many(fields)
        joint.append(signed_errors(res.cameras[0], cams[0])[2:])
        se = res.results[0].stderr
        z.append(np.abs(joint[-1]) / np.array([se["vfov"], se["cx"], se["cy"]]))
        times.append(res.elapsed)
    single_rms = np.sqrt((np.array(single) ** 2).mean(axis=0))
    joint_rms = np.sqrt((np.array(joint) ** 2).mean(axis=0))
    row(["", "vfov °", "cx px", "cy px"])
    row(["---"] * 4)
    row(
        [
            "RMS error, each frame alone",
            fmt(math.degrees(single_rms[0])),
            fmt(single_rms[1]),
            fmt(single_rms[2]),
        ]
    )
    row(
        [
            "RMS error, calibrate_many",
            fmt(math.degrees(joint_rms[0])),
            fmt(joint_rms[1]),
            fmt(joint_rms[2]),
        ]
    )
    row(["ratio", *map(fmt, single_rms / joint_rms)])
    zz = np.array(z)
    row(
        [
            "coverage 1σ / 2σ (joint)",
            *[f"{(zz[:, k] < 1).mean():.2f} / {(zz[:, k] < 2).mean():.2f}" for k in range(3)],
        ]
    )
    print(f"\nmedian time for 10 frames: {1000 * np.median(times):.0f} ms\n")
    row(["frames", "time ms", "ms per frame", "joint iterations"])
    row(["---"] * 4)
    for count in (5, 10, 20, 40):
        _, fields = frames(0, count)
        res = calibrate_many(fields)
        row(
            [
                str(count),
                f"{1000 * res.elapsed:.0f}",
                f"{1000 * res.elapsed / count:.1f}",
                str(res.iterations),
            ]
        )


# -- 7. crops ---------------------------------------------------------------------------------


def study_crops(count: int, seed: int) -> None:
    header("7. Cropped cameras: 240×240 crops of 640×480 images, principal point off-centre")
    rng = np.random.default_rng(seed + 7)
    results: dict[str, list[np.ndarray]] = {}
    for i in range(count):
        big = pf.Pinhole.from_degrees(
            640,
            480,
            vfov_deg=rng.uniform(45, 90),
            roll_deg=rng.uniform(-30, 30),
            pitch_deg=rng.uniform(-45, 45),
        )
        x0, y0 = int(rng.integers(0, 400)), int(rng.integers(0, 240))
        cam = pf.Pinhole(240, 240, big.fx, big.fy, big.cx - x0, big.cy - y0, big.roll, big.pitch)
        clean = pf.perspective_field(big)[y0 : y0 + 240, x0 : x0 + 240]
        noisy = perturb_field(clean, np.random.default_rng(seed + 5000 + i))
        for name, field, kwargs in (
            ("clean, centred", clean, {"estimate_principal_point": False}),
            ("clean, default", clean, {}),
            ("noisy, centred", noisy, {"estimate_principal_point": False}),
            ("noisy, default", noisy, {}),
        ):
            res = calibrate(field, **kwargs)  # type: ignore[arg-type]
            results.setdefault(name, []).append(
                relative(signed_errors(res.camera, cam), (240, 240))
            )
    row(["variant", "stat", *NAMES])
    row(["---"] * 7)
    for name, e in results.items():
        row([name, "median", *map(fmt, np.median(e, axis=0))])
        row(["", "max", *map(fmt, np.max(e, axis=0))])


# -- the picture ------------------------------------------------------------------------------


def picture(
    path: Path, results: list[pf.CalibrationResult], errors: np.ndarray, horizon: np.ndarray
) -> None:
    """|error| against the reported stderr (roll and pitch, log-log), lines at 1σ and 2σ."""
    import cv2

    size, margin = 560, 70
    img = np.full((size + 2 * margin, size + 2 * margin, 3), 255, np.uint8)
    lo, hi = -3.0, 1.0  # decades of degrees

    def to_px(v: float) -> int:
        return int(margin + (math.log10(max(v, 10**lo)) - lo) / (hi - lo) * size)

    def pt(x: float, y: float) -> tuple[int, int]:
        return to_px(x), img.shape[0] - to_px(y)

    for d in range(int(lo), int(hi) + 1):
        v = 10.0**d
        cv2.line(img, pt(v, 10**lo), pt(v, 10**hi), (225, 225, 225), 1)
        cv2.line(img, pt(10**lo, v), pt(10**hi, v), (225, 225, 225), 1)
        label = f"{v:g}"
        cv2.putText(
            img,
            label,
            (to_px(v) - 12, img.shape[0] - margin + 22),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
        cv2.putText(
            img,
            label,
            (margin - 52, img.shape[0] - to_px(v) + 5),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
    for factor, colour in ((1.0, (120, 120, 120)), (2.0, (60, 60, 200))):
        cv2.line(
            img, pt(10**lo, factor * 10**lo), pt(10**hi / factor, 10**hi), colour, 1, cv2.LINE_AA
        )
    for k, marker in ((0, cv2.MARKER_CROSS), (1, cv2.MARKER_TILTED_CROSS)):
        for r, e, hz in zip(results, errors, horizon, strict=True):
            se = math.degrees(r.stderr[NAMES[k]])
            colour = (180, 110, 30) if hz else (30, 140, 230)
            cv2.drawMarker(img, pt(se, math.degrees(abs(e[k]))), colour, marker, 8, 1, cv2.LINE_AA)
    cv2.rectangle(img, (margin, margin), (margin + size, margin + size), (0, 0, 0), 1)
    text = [
        ("reported standard error (deg)", (margin + 150, img.shape[0] - 20)),
        ("actual error (deg)", (8, margin - 20)),
        ("+ roll   x pitch   blue: horizon in view   orange: not", (margin + 10, margin + 22)),
        ("grey: error = stderr   red: error = 2 stderr", (margin + 10, margin + 44)),
    ]
    for s, at in text:
        cv2.putText(img, s, at, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    print(f"\nwrote {path}")


# -- 8. lens models on noisy fields ---------------------------------------------------------

#: The lens cameras of tests/cameras/test_lens_calibration.py at the protocol's size, plus
#: two with weak distortion: (label, camera, estimate).
LENS_POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 84.0, "cy": 56.0}


def lens_cases() -> list[tuple[str, pf.Camera, tuple[str, ...] | None]]:
    w, h = PROTOCOL
    pose = LENS_POSE
    return [
        ("simple radial", pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.18, **pose), ("k1",)),
        ("simple radial, weak", pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.01, **pose), ("k1",)),
        ("radial", pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.2, k2=0.04, **pose), ("k1", "k2")),
        ("division", pf.Division.from_fov(w, h, 1.6, k1=-0.25, **pose), ("k1",)),
        ("kannala_brandt k1", pf.KannalaBrandt.from_fov(w, h, 2.4, k1=0.04, **pose), ("k1",)),
        (
            "kannala_brandt k1, weak",
            pf.KannalaBrandt.from_fov(w, h, 2.4, k1=0.005, **pose),
            ("k1",),
        ),
        ("eucm", pf.EnhancedUnified.from_fov(w, h, 2.4, alpha=0.6, beta=1.15, **pose), None),
        ("fov", pf.FieldOfView.from_fov(w, h, 2.2, omega=0.85, **pose), None),
        ("double_sphere", pf.DoubleSphere.from_fov(w, h, 2.4, xi=-0.2, alpha=0.58, **pose), None),
    ]


def study_lenses(seeds: int, seed: int) -> None:
    header(
        f"8. Lens models on noisy fields: {PROTOCOL[0]}×{PROTOCOL[1]}, the protocol's noise, "
        f"{seeds} noise draws per camera"
    )
    print(
        "Per fitted distortion parameter: its true value, the median |error|, the median "
        "reported standard error, √mean((error/stderr)²) (1 = honest), how many fits call "
        "it significant (beyond 2 stderr of its default; otherwise `message` warns), and the "
        "median time per fit.\n"
    )
    row(
        [
            "camera",
            "parameter",
            "true",
            "median |error|",
            "median stderr",
            "RMS z",
            "significant",
            "median s",
        ]
    )
    row(["---"] * 8)
    for label, cam, estimate in lens_cases():
        field = pf.perspective_field(cam)
        found: dict[str, list[tuple[float, float, bool]]] = {}
        times = []
        for k in range(seeds):
            noisy = perturb_field(field, seed + 1000 + k, sigma_px=SIGMA)
            t0 = time.perf_counter()
            res = calibrate(noisy, model=cam.model, estimate=estimate)
            times.append(time.perf_counter() - t0)
            if not res.success:
                continue
            problem_own = [n for n in res.parameter_names if n not in (*NAMES, "log_focal")]
            for name in problem_own:
                warned = any(
                    w.startswith(f"{name} = ") and "not significant" in w for w in res.warnings
                )
                error = float(getattr(res.camera, name)) - float(getattr(cam, name))
                found.setdefault(name, []).append((error, res.stderr[name], not warned))
        for name, values in found.items():
            err = np.array([v[0] for v in values])
            se = np.array([v[1] for v in values])
            sig = sum(v[2] for v in values)
            row(
                [
                    label,
                    name,
                    fmt(float(getattr(cam, name))),
                    fmt(float(np.median(np.abs(err)))),
                    fmt(float(np.median(se))),
                    f"{float(np.sqrt(np.mean((err / se) ** 2))):.2f}",
                    f"{sig} / {len(values)}",
                    f"{float(np.median(times)):.2f}",
                ]
            )


# -- 9. the zoo ------------------------------------------------------------------------------

ZOO_SIZE = (320, 240)
ZOO_POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 166.0, "cy": 112.5}


def zoo_cases(
    models: str | None = None,
) -> list[tuple[str, pf.Camera, tuple[str, ...] | None]]:
    """A camera of every model (COLMAP's names where they differ), every own parameter set.

    ``models``: comma-separated names to keep (the pinhole always comes first: the ratios'
    denominator); None keeps all.
    """
    cases = _zoo_cases()
    if models is None:
        return cases
    keep = {"PINHOLE", *models.upper().split(",")}
    return [case for case in cases if case[0] in keep]


def _zoo_cases() -> list[tuple[str, pf.Camera, tuple[str, ...] | None]]:
    w, h = ZOO_SIZE
    pose = ZOO_POSE
    kb = {"k1": 0.04, "k2": -0.01, "k3": 0.002, "k4": -5e-4}
    tangential = {"p1": 1e-3, "p2": -8e-4}
    prism = {"s1": 5e-4, "s2": -3e-4, "s3": 4e-4, "s4": 2e-4}
    opencv = {"k1": -0.2, "k2": 0.04, **tangential}
    full = {**opencv, "k3": 0.01, "k4": 0.05, "k5": -0.01, "k6": 0.005}
    rad_tan = {**kb, "k5": 1e-4, "k6": -2e-5, **tangential, **prism}
    return [
        ("PINHOLE", pf.Pinhole.from_fov(w, h, 1.2, **pose), None),
        ("EQUIRECTANGULAR", pf.Equirectangular(w, h, 80.0, 80.0, w / 2, 112.5, 0.14, -0.26), None),
        ("UNIFIED", pf.UnifiedSpherical.from_fov(w, h, 2.0, xi=0.8, **pose), None),
        ("SIMPLE_RADIAL", pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.18, **pose), ("k1",)),
        ("RADIAL", pf.BrownConrady.from_fov(w, h, 1.2, k1=-0.2, k2=0.04, **pose), ("k1", "k2")),
        ("OPENCV", pf.BrownConrady.from_fov(w, h, 1.2, **opencv, **pose), tuple(opencv)),
        ("FULL_OPENCV", pf.BrownConrady.from_fov(w, h, 1.2, **full, **pose), tuple(full)),
        ("DIVISION", pf.Division.from_fov(w, h, 1.6, k1=-0.25, **pose), None),
        ("EUCM", pf.EnhancedUnified.from_fov(w, h, 2.4, alpha=0.6, beta=1.15, **pose), None),
        ("FOV", pf.FieldOfView.from_fov(w, h, 2.2, omega=0.85, **pose), None),
        ("DOUBLE_SPHERE", pf.DoubleSphere.from_fov(w, h, 2.4, xi=-0.2, alpha=0.58, **pose), None),
        ("OPENCV_FISHEYE", pf.KannalaBrandt.from_fov(w, h, 2.4, **kb, **pose), tuple(kb)),
        (
            "THIN_PRISM_FISHEYE",
            pf.ThinPrismFisheye.from_fov(w, h, 2.4, **kb, **tangential, **prism, **pose),
            (*kb, *tangential, *prism),
        ),
        (
            "RAD_TAN_THIN_PRISM_FISHEYE",
            pf.RadTanThinPrismFisheye.from_fov(w, h, 2.4, **rad_tan, **pose),
            tuple(rad_tan),
        ),
    ]


def _timed(fn: Callable[[], object]) -> tuple[float, float, object]:
    """Wall-clock and CPU seconds of one call, and its result."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def study_zoo(repeat: int, held_spread: str | None = "typical", models: str | None = None) -> None:
    header(
        f"9. The zoo: clean {ZOO_SIZE[0]}×{ZOO_SIZE[1]} fields, every nonzero parameter "
        f"estimated, best of {repeat}, held_spread={held_spread!r}"
    )
    print(
        "Each model's calibrate takes turns with the pinhole's (pinhole, model, pinhole, "
        "...), and each ratio is of the best of the repeats in those turns: the wall-clock "
        "ratio (× pinhole) and the CPU-time ratio (× CPU, the process's own time, which "
        "other jobs on the machine disturb less).\n"
    )
    cells = ["model", "ms", "× pinhole", "× CPU", "roll °", "pitch °", "focal rel", "pp rel"]
    row([*cells, "own", "nfev"])
    row(["---"] * 10)
    cases = zoo_cases(models)
    pinhole_field = pf.perspective_field(cases[0][1])

    def pinhole() -> object:
        return calibrate(pinhole_field)

    for name, cam, estimate in cases:
        field = pf.perspective_field(cam)

        def fit(
            field: pf.PerspectiveField = field,
            cam: pf.Camera = cam,
            estimate: tuple[str, ...] | None = estimate,
        ) -> object:
            return calibrate(field, model=cam.model, estimate=estimate, held_spread=held_spread)

        walls, cpus, base_walls, base_cpus = [], [], [], []
        res = None
        for _ in range(repeat):
            wall, cpu, _ = _timed(pinhole)
            base_walls.append(wall)
            base_cpus.append(cpu)
            wall, cpu, res = _timed(fit)
            walls.append(wall)
            cpus.append(cpu)
        t, base = min(walls), min(base_walls)
        cpu_ratio = min(cpus) / min(base_cpus)
        assert isinstance(res, pf.calibration.CalibrationResult)
        got = res.camera
        timing = [name, f"{1000 * t:.1f}", f"{t / base:.1f}", f"{cpu_ratio:.1f}"]
        if got is None:
            row([*timing, "failed", res.message, "", "", "", ""])
            continue
        own = [p.name for p in cam.parameters if (p.name in estimate if estimate else p.estimated)]
        errors = [
            abs(math.degrees(math.remainder(got.roll - cam.roll, 2 * math.pi))),
            abs(math.degrees(got.pitch - cam.pitch)),
            abs(got.fy / cam.fy - 1),  # type: ignore[attr-defined]
            max(
                abs(got.cx - cam.cx) / cam.width,  # type: ignore[attr-defined]
                abs(got.cy - cam.cy) / cam.height,  # type: ignore[attr-defined]
            ),
            max((abs(getattr(got, n) - getattr(cam, n)) for n in own), default=0.0),
        ]
        row([*timing, *(f"{e:.1e}" for e in errors), str(res.nfev)])


def _zoo_instructions_child(calls: int, held_spread: str | None, models: str | None) -> None:
    """Under callgrind (``study_zoo_instructions``): each model's calls between two dumps.

    ``os.getpriority`` is the marker: callgrind dumps its counts before each call of it
    (``--dump-before=getpriority``), so each model's ``calls`` calibrations (after a
    warm-up call, dumped with the set-up) are one part of the output.
    """
    for _, cam, estimate in zoo_cases(models):
        field = pf.perspective_field(cam)
        for k in range(calls + 1):
            if k < 2:
                os.getpriority(os.PRIO_PROCESS, 0)  # the warm-up call is before the dump
            calibrate(field, model=cam.model, estimate=estimate, held_spread=held_spread)
        os.getpriority(os.PRIO_PROCESS, 0)


def study_zoo_instructions(calls: int, held_spread: str | None, models: str | None) -> None:
    """The zoo's instruction counts (callgrind; independent of the machine's load)."""
    header(
        f"9b. The zoo in instructions (valgrind --tool=callgrind, {calls} calls a model after "
        f"a warm-up call), held_spread={held_spread!r}"
    )
    totals = callgrind_parts(
        [
            __file__,
            "--zoo-child",
            str(calls),
            "--held-spread",
            str(held_spread),
            *(["--models", models] if models else []),
        ]
    )
    # three parts a model: what came before its warm-up, the warm-up, its calls
    cases = zoo_cases(models)
    counts = totals[2::3][: len(cases)]
    row(["model", "M instructions a call", "× pinhole"])
    row(["---"] * 3)
    base = counts[0] / calls
    for (name, _, _), count in zip(cases, counts, strict=True):
        row([name, f"{count / calls / 1e6:.1f}", f"{count / calls / base:.2f}"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=200, help="cameras per study")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=7, help="repeats of the timings")
    parser.add_argument("--trials", type=int, default=30, help="cameras of the many-image study")
    parser.add_argument("--picture", type=Path, default=None, help="write the error-vs-stderr PNG")
    parser.add_argument("--lens-seeds", type=int, default=10, help="noise draws per lens camera")
    parser.add_argument(
        "--studies", default="12345678", help="which studies to run (digits, default all)"
    )
    parser.add_argument("--zoo", action="store_true", help="only the zoo's table (study 9)")
    parser.add_argument(
        "--held-spread",
        default="typical",
        help="the zoo's calibrate(held_spread=...): typical (default) or None",
    )
    parser.add_argument(
        "--instructions",
        type=int,
        default=0,
        metavar="CALLS",
        help="with --zoo: the zoo's callgrind instruction counts of CALLS calls a model",
    )
    parser.add_argument("--models", default=None, help="with --zoo: only these (comma-separated)")
    parser.add_argument("--zoo-child", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    held_spread = None if args.held_spread == "None" else args.held_spread
    if args.zoo_child:
        _zoo_instructions_child(args.zoo_child, held_spread, args.models)
        return
    if args.zoo and args.instructions:
        study_zoo_instructions(args.instructions, held_spread, args.models)
        return
    if args.zoo:
        args.studies = "9"
    print("# pfields.calibration benchmark\n")
    print(
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy "
        f"{scipy.__version__}, {platform.machine()}, {os.cpu_count()} cores, "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}, load average "
        f"{os.getloadavg()[0]:.2f} at the start; the calibration's compiled kernels "
        f"(pfields[fast], every-pixel fits of {solver.MIN_SAMPLES}+ pixels): "
        f"{'on' if solver.KERNELS.module() is not None else 'off'}"
    )
    rng = np.random.default_rng(args.seed)
    calibrate(pf.perspective_field(pf.Pinhole.from_degrees(64, 48, vfov_deg=60)))  # imports
    if "1" in args.studies:
        study_clean(random_pinholes(args.count, rng))
    if "2" in args.studies:
        study_speed(args.repeat)
    protocol = random_pinholes(args.count, np.random.default_rng(args.seed), PROTOCOL, pitch=45)
    bound = None
    if set("35") & set(args.studies):
        b = Bound(PROTOCOL, SIGMA, math.radians(NOISE_DEG), WHITE)
        bound = np.array([b.variances(c) for c in protocol])
    if "3" in args.studies:
        assert bound is not None
        found = study_protocol(protocol, bound, args.seed)
        if args.picture is not None:
            res, err = found["default"]  # type: ignore[misc]
            picture(args.picture, res, err, found["horizon"])  # type: ignore[arg-type]
    if "4" in args.studies:
        study_coverage(protocol, args.seed)
    if "5" in args.studies:
        assert bound is not None
        study_priors(protocol, bound, args.seed)
    if "6" in args.studies:
        study_many(args.trials)
    if "7" in args.studies:
        study_crops(max(20, args.count // 4), args.seed)
    if "8" in args.studies:
        study_lenses(args.lens_seeds, args.seed)
    if "9" in args.studies:
        study_zoo(args.repeat, held_spread, args.models)
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
