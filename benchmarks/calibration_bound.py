"""Calibration at the information bound, and honest standard errors, for every model.

The protocol of issue 25 (item 2): each model's camera (a real lens: tangential and prism
terms nonzero where the model has them) at 160×120 with random roll, pitch and principal
point; independent Gaussian noise of 2° on every pixel's up angle and latitude
(``perturb_field(..., sigma_px=0, outlier_fraction=0, white_fraction=1)``); the default
estimate set; every pixel used (``max_pixels=None``). Per model it prints

- RMS error / RMS √bound of roll and pitch over the cameras, where the bound is the exact
  Cramér–Rao bound ``σ² (JᵀJ)⁻¹`` of the fitted parameter set (``J`` the Jacobian of the
  residuals at the true camera, ``σ`` the noise) — with the model's declared priors, the
  bound of the posterior ``(JᵀJ/σ² + Λ)⁻¹``
  ([`information_bound`][pfields.calibration.bound.information_bound]); 1 = efficient;
- the coverage of the reported standard errors: the fraction of the roll and pitch errors,
  and of every estimated parameter's, within 1 and 2 reported standard errors (68 % and
  95 % if honest) — the reported covariance includes the held parameters' share
  (``held_spread="typical"``, ``result.held_covariance``); the unwidened coverage (the plain
  covariance, ``covariance − held_covariance``) is printed beside it;
- the median time of a fit.

The lenses of ``DRAW_HELD`` (``FULL_OPENCV_DRAWN``, ``THIN_PRISM_FISHEYE_DRAWN``) draw each
camera's own parameters that the lens does not set (the held terms, and the prism
fisheyes' ``k2``) uniformly from their typical ranges: the population that the widening
describes, so their coverage tests it. The fixed lenses have their held terms at the held
values, 0: the widening then adds only what the residuals cannot rule out (session 32's
posterior widening), which for terms the estimated ones absorb is the prior's.

Every ratio and coverage is printed with its 95 % sampling interval, ``1.05 (0.86–1.27)``:
the 2.5 and 97.5 percentiles of the figure over ``BOOTSTRAP`` resamplings of the cameras
(with replacement; a fixed seed), so a figure whose interval holds the target is not a
miss of the estimator but of the sample: with 10 cameras the RMS ratio spans about ±25 %
and a coverage ±10–15 %; ``--cameras 40`` halves that.

The equirectangular ``cx`` is a gauge (a shift of it is a turn about the vertical axis that
changes no field; ``pfields.calibration.equirectangular.regauge``): the fitted camera is
compared with the truth after moving it to the truth's ``cx``.

``--correlated`` runs instead the correlated-noise protocol of the project's bound study
(``benchmarks/calibrate.py``, study 3: pinholes at 160×120, 2° noise smooth over σ = 4 px
with a 1 % white floor, 5 % outliers, principal point estimated; the exact Cramér–Rao
bound of that noise over every pixel) for least squares (the default) and GLS
(``whiten=True``): the efficiency ``√mean((error / √CRLB)²)`` of roll, pitch, vfov, cx, cy
with its 95 % interval, the coverage of the reported standard errors and the median CPU
time of a fit.

Every fit prints a line to stderr (its camera index, success, cost, evaluations, seconds).
``--only 3,5`` fits only those cameras (0-based) of the ``--cameras`` drawn: the others are
drawn all the same, so camera ``k`` is the same field in every run, and a failure of a
study is reproduced alone (``--save`` keeps its field for a closer look).

Run ``python benchmarks/calibration_bound.py [--cameras 40] [--models opencv,fov]
[--only 3,5]`` or ``python benchmarks/calibration_bound.py --correlated [--cameras 200]``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Callable

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import pfields as pf
from pfields.calibration import perturb_field
from pfields.calibration.bound import information_bound
from pfields.calibration.equirectangular import regauge

SIZE = (160, 120)
NOISE_DEG = 2.0

#: A real lens: (label, model, vfov in radians, own parameters).
LENSES: list[tuple[str, str, float, dict[str, float]]] = [
    ("PINHOLE", "pinhole", 1.0, {}),
    ("SIMPLE_RADIAL", "brown_conrady", 1.0, {"k1": -0.18}),
    ("RADIAL", "brown_conrady", 1.0, {"k1": -0.2, "k2": 0.04}),
    ("OPENCV", "brown_conrady", 1.0, {"k1": -0.2, "k2": 0.04, "p1": 1e-3, "p2": -8e-4}),
    (
        "FULL_OPENCV",
        "brown_conrady",
        1.0,
        {"k1": -0.2, "k2": 0.04, "p1": 1e-3, "p2": -8e-4, "k3": 5e-3, "k4": 0.02},
    ),
    ("OPENCV_FISHEYE", "kannala_brandt", 2.4, {"k1": 0.04}),
    (
        "THIN_PRISM_FISHEYE",
        "thin_prism_fisheye",
        2.4,
        {"k1": 0.04, "p1": 5e-4, "p2": -4e-4, "s1": 6e-4, "s3": -5e-4},
    ),
    (
        "RAD_TAN_THIN_PRISM_FISHEYE",
        "rad_tan_thin_prism_fisheye",
        2.4,
        {"k1": 0.04, "p1": 5e-4, "p2": -4e-4, "s1": 6e-4, "s3": -5e-4},
    ),
    ("FULL_OPENCV_DRAWN", "brown_conrady", 1.0, {"k1": -0.2, "k2": 0.04, "p1": 1e-3, "p2": -8e-4}),
    (
        "THIN_PRISM_FISHEYE_DRAWN",
        "thin_prism_fisheye",
        2.4,
        {"k1": 0.04, "p1": 5e-4, "p2": -4e-4, "s1": 6e-4, "s3": -5e-4},
    ),
    ("FOV", "fov", 2.2, {"omega": 0.85}),
    ("DIVISION", "division", 1.6, {"k1": -0.25}),
    ("UNIFIED", "unified", 2.0, {"xi": 0.6}),
    ("EUCM", "eucm", 2.4, {"alpha": 0.6, "beta": 1.15}),
    ("DOUBLE_SPHERE", "double_sphere", 2.4, {"xi": -0.2, "alpha": 0.58}),
    ("EQUIRECTANGULAR", "equirectangular", 1.6, {}),
]


#: Lenses whose own parameters not given in ``LENSES`` (the default set's held terms, and
#: the prism fisheyes' ``k2``) are drawn, for each camera, uniformly from their typical
#: range (``Parameter.typical``): the population that ``held_spread="typical"`` describes,
#: so their coverage tests its honesty.
DRAW_HELD = {"FULL_OPENCV_DRAWN", "THIN_PRISM_FISHEYE_DRAWN"}


def drawn(model: str, own: dict[str, float], rng: np.random.Generator) -> dict[str, float]:
    """``own`` with every other own parameter of the model drawn from its typical range."""
    out = dict(own)
    for p in pf.cameras.MODELS[model].parameters:
        if p.name not in own:
            out[p.name] = float(rng.uniform(*p.typical))
    return out


def random_camera(
    model: str, vfov: float, own: dict[str, float], rng: np.random.Generator
) -> pf.Camera:
    """A camera of ``model``: roll, pitch U[−30°, 30°], principal point ±5 % of the size."""
    w, h = SIZE
    cls: Callable[..., pf.Camera] = pf.cameras.MODELS[model].from_fov  # type: ignore[attr-defined]
    return cls(
        w,
        h,
        vfov,
        roll=math.radians(rng.uniform(-30, 30)),
        pitch=math.radians(rng.uniform(-30, 30)),
        cx=w / 2 + rng.uniform(-0.05, 0.05) * w,
        cy=h / 2 + rng.uniform(-0.05, 0.05) * h,
        **own,
    )


def errors(res: pf.calibration.CalibrationResult, truth: pf.Camera) -> np.ndarray:
    """The estimate minus the truth, in the order and units of ``res.parameter_names``."""
    cam = res.camera
    assert cam is not None
    if isinstance(cam, pf.Equirectangular):
        cam = regauge(cam, float(truth.cx))  # type: ignore[attr-defined]
    out = []
    for name in res.parameter_names:
        if name == "roll":
            out.append(math.remainder(cam.roll - truth.roll, 2 * math.pi))
        elif name == "pitch":
            out.append(cam.pitch - truth.pitch)
        elif name == "log_focal":
            out.append(math.log(cam.fy / truth.fy))  # type: ignore[attr-defined]
        else:
            out.append(float(getattr(cam, name)) - float(getattr(truth, name)))
    return np.array(out)


#: Resamplings of the cameras for the sampling intervals.
BOOTSTRAP = 2000


def figures(err: np.ndarray, bound: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Roll and pitch RMS / RMS √bound; 1σ and 2σ coverage of roll and pitch, and of all.

    ``err``, ``bound`` ``(K, 2)``: the cameras' roll and pitch errors and bound variances;
    ``z`` ``(K, P)``: every estimated parameter's error over its reported standard error.
    """
    ratio = np.sqrt(np.mean(err**2, axis=0) / np.mean(bound, axis=0))
    a_rp, a_all = np.abs(z[:, :2]), np.abs(z)
    cover = [np.mean(a <= k) for k in (1, 2) for a in (a_rp, a_all)]
    return np.array([ratio[0], ratio[1], *cover])


def intervals(err: np.ndarray, bound: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """The 95 % bootstrap intervals of ``figures`` over the cameras, shape (2, 6)."""
    rng = np.random.default_rng(seed)
    k = err.shape[0]
    draws = np.array(
        [figures(err[i], bound[i], z[i]) for i in rng.integers(0, k, size=(BOOTSTRAP, k))]
    )
    out: np.ndarray = np.percentile(draws, [2.5, 97.5], axis=0)
    return out


def save(path: str, records: list[tuple[pf.Camera, object, object]]) -> None:
    """Pickle the (truth, noisy field, result) of every camera so far to ``path``.

    Written to a temporary name in the same folder and renamed into place.
    """
    import pickle

    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "wb") as out:
        pickle.dump(records, out)
    os.replace(tmp, path)


def study(
    label: str,
    model: str,
    vfov: float,
    own: dict[str, float],
    cameras: int,
    seed: int,
    save_to: str = "",
    only: frozenset[int] = frozenset(),
) -> list[str]:
    rng = np.random.default_rng(seed)
    records: list[tuple[pf.Camera, object, object]] = []
    sigma = math.radians(NOISE_DEG)
    err_rp, bound_rp, z, z_plain, times, failed = [], [], [], [], [], 0
    names: tuple[str, ...] = ()
    for index in range(cameras):
        truth = random_camera(
            model, vfov, drawn(model, own, rng) if label in DRAW_HELD else own, rng
        )
        clean = pf.perspective_field(truth)
        noisy = perturb_field(
            clean, rng, noise_deg=NOISE_DEG, sigma_px=0, outlier_fraction=0, white_fraction=1
        )
        if only and index not in only:
            continue  # drawn all the same: camera ``index`` is the same in every run
        t0 = time.perf_counter()
        res = pf.calibrate(noisy, model=model, max_pixels=None)
        times.append(time.perf_counter() - t0)
        print(
            f"  {label} camera {index}: success {res.success}, cost {res.cost:.12g}, "
            f"nfev {res.nfev}, iterations {res.iterations}, {times[-1]:.1f} s",
            file=sys.stderr,
            flush=True,
        )
        if save_to:
            records.append((truth, noisy, res))
            save(save_to, records)
        if not res.success or res.camera is None:
            failed += 1
            print(f"  {label}: failed: {res.message[:160]}", file=sys.stderr, flush=True)
            continue
        names = res.parameter_names
        e = errors(res, truth)
        crb = information_bound(truth, sigma)[1]  # type: ignore[arg-type]
        err_rp.append(e[:2])
        bound_rp.append(np.diagonal(crb)[:2])
        se = np.sqrt(np.diagonal(res.covariance))
        z.append(e / se)
        plain = np.diagonal(res.covariance - res.held_covariance)
        z_plain.append(e / np.sqrt(np.maximum(plain, 0.0)))
    if not err_rp:
        return [label, "—", "—", "—", "—", "—", str(failed), f"{np.median(times):.2f}", ""]
    err, bound, zs, zp = np.array(err_rp), np.array(bound_rp), np.array(z), np.array(z_plain)
    value = figures(err, bound, zs)
    low, high = intervals(err, bound, zs, seed)
    # the plain covariance (held_spread=None): its coverage of roll, pitch and of all
    plain = figures(err, bound, zp)
    plain_cover = " / ".join(f"{100 * plain[j]:.0f}" for j in (2, 3, 4, 5)) + " %"

    def ratio(i: int) -> str:
        return f"{value[i]:.2f} ({low[i]:.2f}–{high[i]:.2f})"

    def cover(i: int) -> str:
        cells = (
            f"{100 * value[j]:.0f} ({100 * low[j]:.0f}–{100 * high[j]:.0f})" for j in (i, i + 1)
        )
        return " / ".join(cells) + " %"

    return [
        label,
        ratio(0),
        ratio(1),
        cover(2),
        cover(4),
        plain_cover,
        str(failed),
        f"{np.median(times):.2f}",
        ", ".join(names[3:]),
    ]


def correlated(cameras: int, seed: int) -> None:
    """The correlated protocol, least squares against GLS (``--correlated``)."""
    from calibrate import (  # benchmarks/calibrate.py: the protocol and its bound
        NAMES,
        PROTOCOL,
        SIGMA,
        WHITE,
        Bound,
        protocol_fields,
        random_pinholes,
        signed_errors,
    )
    from calibrate import NOISE_DEG as PROTOCOL_NOISE_DEG

    cams = random_pinholes(cameras, np.random.default_rng(seed), PROTOCOL, pitch=45)
    bound_of = Bound(PROTOCOL, SIGMA, math.radians(PROTOCOL_NOISE_DEG), WHITE)
    bound = np.array([bound_of.variances(c) for c in cams])
    fields = protocol_fields(cams, seed)
    print(
        f"Correlated protocol: {cameras} pinholes {PROTOCOL[0]}×{PROTOCOL[1]}, "
        f"{PROTOCOL_NOISE_DEG:g}° noise smooth over σ = {SIGMA:g} px (+{100 * WHITE:g} % "
        f"white), 5 % outliers (seed {seed}); load {os.getloadavg()[0]:.1f}. Efficiency "
        "√mean((error / √CRLB)²), 1 = the bound, in brackets its 95 % interval (bootstrap "
        "over the cameras); coverage of roll, pitch, vfov, cx, cy pooled\n"
    )
    head = ["variant", *NAMES, "1σ / 2σ cover", "median CPU ms"]
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, cameras, size=(BOOTSTRAP, cameras))
    variants = (("least squares (default)", {}), ("GLS (whiten=True)", {"whiten": True}))
    found = []
    for label, options in variants:
        z_bound, z_se, cpu = [], [], []
        for field, cam, b in zip(fields, cams, bound, strict=True):
            t0 = time.process_time()
            res = pf.calibrate(field, **options)  # type: ignore[arg-type]
            cpu.append(time.process_time() - t0)
            err = signed_errors(res.camera, cam)
            z_bound.append(err / np.sqrt(b))
            z_se.append(err / np.array([res.stderr[k] for k in NAMES]))
        zb, zs = np.array(z_bound), np.abs(np.array(z_se))
        eff = np.sqrt(np.mean(zb**2, axis=0))
        low, high = np.percentile(np.sqrt(np.mean(zb[draws] ** 2, axis=1)), [2.5, 97.5], axis=0)
        cells = [f"{e:.3f} ({lo:.2f}–{hi:.2f})" for e, lo, hi in zip(eff, low, high, strict=True)]
        cover = f"{100 * np.mean(zs <= 1):.0f} / {100 * np.mean(zs <= 2):.0f} %"
        row = [label, *cells, cover, f"{1000 * np.median(cpu):.0f}"]
        print("| " + " | ".join(row) + " |", flush=True)
        found.append(zb)
    # the ratio of the two on the same fields: its interval is much narrower (paired)
    ls, gls = found
    ratio = np.sqrt(np.mean(gls**2, axis=0) / np.mean(ls**2, axis=0))
    paired = np.sqrt(np.mean(gls[draws] ** 2, axis=1) / np.mean(ls[draws] ** 2, axis=1))
    low, high = np.percentile(paired, [2.5, 97.5], axis=0)
    cells = [f"{r:.3f} ({lo:.2f}–{hi:.2f})" for r, lo, hi in zip(ratio, low, high, strict=True)]
    print("| " + " | ".join(["GLS / least squares", *cells, "", ""]) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cameras", type=int, default=40, help="cameras per model")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--models", default="", help="comma-separated labels (default: all)")
    parser.add_argument(
        "--only",
        default="",
        help="comma-separated camera indices (0-based) to fit; the others are drawn, not fitted",
    )
    parser.add_argument(
        "--correlated", action="store_true", help="the correlated protocol: least squares vs GLS"
    )
    parser.add_argument(
        "--save",
        default="",
        help="pickle every camera's (truth, noisy field, result) to SAVE.LABEL.pkl",
    )
    args = parser.parse_args()
    if args.correlated:
        correlated(args.cameras, args.seed)
        return
    chosen = {m.strip().upper() for m in args.models.split(",") if m.strip()}
    print(
        f"{SIZE[0]}×{SIZE[1]}, independent {NOISE_DEG:g}° noise on up and latitude, every "
        f"pixel, default estimate set, {args.cameras} cameras a model (seed {args.seed}); "
        f"load {os.getloadavg()[0]:.1f}; in brackets the 95 % sampling interval over the "
        "cameras (bootstrap)\n"
    )
    head = ["model", "roll RMS/bound", "pitch RMS/bound", "1σ cover", "2σ cover"]
    head += ["unwidened 1σ, 2σ cover", "failed"]
    # cover: of the roll and pitch errors / of every estimated parameter's; unwidened: the
    # same four (1σ roll-pitch / all, 2σ roll-pitch / all) with the plain covariance
    head += ["median s", "estimated besides roll, pitch, focal"]
    print("| " + " | ".join(head) + " |")
    print("|" + " --- |" * len(head))
    for k, (label, model, vfov, own) in enumerate(LENSES):
        if chosen and label not in chosen:
            continue
        save_to = f"{args.save}.{label}.pkl" if args.save else ""
        only = frozenset(int(i) for i in args.only.split(",") if i.strip())
        cells = study(label, model, vfov, own, args.cameras, args.seed + 1000 * k, save_to, only)
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
