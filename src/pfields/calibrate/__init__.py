"""Camera parameters from Perspective Fields.

:func:`calibrate` fits a camera model (roll, pitch, focal, principal point, and ξ for
the unified model) to a field by robust nonlinear least squares over a regular
subsample of its pixels, from a closed-form start that needs no guess. The result
carries the camera, the solver's report and a covariance scaled by the residual
variance. :func:`perturb_field` is the noise protocol of the benchmark.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import as_float_array, check_finite
from ..cameras import Camera, Equirectangular, Pinhole, UnifiedSpherical
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import PerspectiveField
from ._initial import candidates
from ._noise import perturb_field
from ._problem import (
    F64,
    MODELS,
    Problem,
    Samples,
    equirectangular_residuals,
    pinhole_residuals,
    robust_cost,
    unified_residuals,
)

__all__ = [
    "DEFAULT_LOSS_SCALE",
    "DEFAULT_MAX_PIXELS",
    "CalibrationResult",
    "calibrate",
    "centred_vfov",
    "perturb_field",
]

Model = Literal["pinhole", "unified", "equirectangular"]
Loss = Literal["linear", "huber", "soft_l1", "cauchy", "arctan"]

#: Default number of pixels the residuals are computed on (a regular grid).
DEFAULT_MAX_PIXELS = 4096
#: Default angle error (radians) at which the robust loss starts to down-weight.
DEFAULT_LOSS_SCALE = math.radians(3.0)

_LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")
#: Residuals and analytic Jacobian of each model.
_KERNELS = {
    "pinhole": pinhole_residuals,
    "unified": unified_residuals,
    "equirectangular": equirectangular_residuals,
}
#: Termination tolerances of the solver (scipy's ftol, xtol, gtol).
_TOLERANCE = 1e-10


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found, and how sure it is.

    Attributes
    ----------
    camera : Camera or None
        The estimated camera (angles in radians, lengths in pixels), roll in
        ``(−π, π]``, pitch in ``[−π/2, π/2]``. ``None`` only when no estimate could be
        formed (no usable pixels, no initial guess).
    success : bool
        The solver converged (scipy's ``status > 0``) to finite parameters that the
        field determines (non-singular Jacobian).
    message : str
        What happened, in words.
    cost : float
        Final robust cost ``0.5 · Σ ρ(r²)`` over the residuals (scipy's convention);
        NaN when nothing was solved.
    iterations : int
        Solver iterations (Jacobian evaluations).
    nfev : int
        Residual evaluations.
    covariance : ndarray, shape (P, P)
        Covariance of the parameters, in the order of ``parameter_names`` and their
        units: ``σ² (JᵀJ)⁻¹`` with ``J`` the (robust-loss) Jacobian at the solution and
        ``σ² = 2 · cost / (m − P)`` the residual variance (``m`` residuals). It tends to
        0 on exact fields. ``inf`` where the field does not determine the parameters.
    parameter_names : tuple of str
        The estimated parameters: ``roll``, ``pitch`` (radians), ``log_focal`` (or
        ``log_fx``, ``log_fy``; natural log of pixels), ``cx``, ``cy`` (pixels, when
        estimated), ``xi`` (unified).
    stderr : dict of str to float
        Standard errors: ``roll``, ``pitch``, ``vfov`` (radians; the vfov of
        :func:`centred_vfov`), ``focal`` or ``fx``, ``fy`` (pixels), ``cx``, ``cy``
        (pixels, when estimated) and ``xi``. They assume independent residuals; see
        ``docs/calibration.md`` for spatially correlated errors.
    num_pixels : int
        Number of pixels the residuals were computed on.
    initial_camera : Camera or None
        Where the solver started.
    elapsed : float
        Wall time of the call in seconds.
    """

    camera: Camera | None
    success: bool
    message: str
    cost: float
    iterations: int
    nfev: int
    covariance: NDArray[np.float64]
    parameter_names: tuple[str, ...]
    stderr: dict[str, float]
    num_pixels: int
    initial_camera: Camera | None
    elapsed: float


def _failure(
    problem: Problem, message: str, start: float, *, num_pixels: int, initial: Camera | None
) -> CalibrationResult:
    p = problem.size
    covariance = np.full((p, p), np.inf)
    covariance.setflags(write=False)
    return CalibrationResult(
        camera=initial,
        success=False,
        message=message,
        cost=math.nan,
        iterations=0,
        nfev=0,
        covariance=covariance,
        parameter_names=problem.names,
        stderr=dict.fromkeys(_stderr_names(problem), math.inf),
        num_pixels=num_pixels,
        initial_camera=initial,
        elapsed=time.perf_counter() - start,
    )


def _stderr_names(problem: Problem) -> list[str]:
    names = ["roll", "pitch", "vfov"]
    names += ["fx", "fy"] if problem.separate_focals else ["focal"]
    names += [n for n in ("cx", "cy", "xi") if n in problem.names]
    return names


def _check_field(field: object) -> PerspectiveField:
    if not isinstance(field, PerspectiveField):
        raise InvalidTypeError(f"field must be a PerspectiveField; got {type(field).__name__}")
    if len(field.shape) != 2:
        raise InvalidInputError(
            f"field must be an image field with up (H, W, 2); got up of shape "
            f"{field.up.shape} — calibrate one image at a time"
        )
    return field


def _check_weights(name: str, value: ArrayLike | None, shape: tuple[int, ...]) -> F64 | None:
    if value is None:
        return None
    w = as_float_array(name, value)
    if w.shape != shape:
        raise InvalidInputError(f"{name} must have the field's shape {shape}; got {w.shape}")
    if not np.isfinite(w).all():
        raise InvalidInputError(
            f"{name} must be finite; got {int((~np.isfinite(w)).sum())} non-finite"
        )
    if (w < 0).any():
        raise InvalidInputError(f"{name} must be ≥ 0; got values down to {float(w.min()):g}")
    out: F64 = w.astype(np.float64, copy=False)
    return out


def _check_mask(value: ArrayLike | None, shape: tuple[int, ...]) -> NDArray[np.bool_] | None:
    if value is None:
        return None
    m = np.asarray(value)
    if m.dtype != np.bool_:
        raise InvalidTypeError(f"mask must be a bool array (True = use the pixel); got {m.dtype}")
    if m.shape != shape:
        raise InvalidInputError(f"mask must have the field's shape {shape}; got {m.shape}")
    return m


def _check_initial(
    initial: object, model: str, field: PerspectiveField
) -> Pinhole | UnifiedSpherical | Equirectangular | None:
    if initial is None:
        return None
    if not isinstance(initial, (Pinhole, UnifiedSpherical, Equirectangular)):
        raise InvalidTypeError(
            "initial must be a Pinhole, UnifiedSpherical or Equirectangular camera; "
            f"got {type(initial).__name__}"
        )
    if (initial.height, initial.width) != field.shape:
        raise InvalidInputError(
            f"initial camera is {initial.width}×{initial.height} but the field is "
            f"{field.shape[1]}×{field.shape[0]} (W×H)"
        )
    if model == "equirectangular" and not isinstance(initial, Equirectangular):
        raise InvalidInputError("initial must be an Equirectangular camera for that model")
    if model != "equirectangular" and isinstance(initial, Equirectangular):
        raise InvalidInputError(f"an Equirectangular initial camera cannot start a {model} fit")
    return initial


def _grid(usable: NDArray[np.bool_], max_pixels: int | None) -> NDArray[np.intp]:
    """Flat indices of the usable pixels on the sampling grid."""
    if max_pixels is None:
        return np.flatnonzero(usable)
    count = int(usable.sum())
    stride = max(1, math.isqrt(count // max_pixels)) if count > max_pixels else 1
    while True:
        o = stride // 2
        sub = usable[o::stride, o::stride]
        if int(sub.sum()) <= max_pixels:
            break
        stride += 1
    rows, cols = np.nonzero(sub)
    return (rows * stride + o) * usable.shape[1] + cols * stride + o  # type: ignore[no-any-return]


def _samples(
    field: PerspectiveField,
    weights: F64 | None,
    mask: NDArray[np.bool_] | None,
    max_pixels: int | None,
    weight: float,
) -> Samples:
    usable = field.valid.copy()
    if mask is not None:
        usable &= mask
    if weights is not None:
        usable &= weights > 0
    idx = _grid(usable, max_pixels)
    w = field.shape[1]
    xy = np.stack([idx % w + 0.5, idx // w + 0.5], axis=1).astype(np.float64)
    up = field.up.reshape(-1, 2)[idx].astype(np.float64)
    up /= np.linalg.norm(up, axis=1)[:, None]
    latitude = field.latitude.reshape(-1)[idx].astype(np.float64)
    if weights is None:
        pixel = np.ones(idx.shape[0])
    else:
        pixel = weights.reshape(-1)[idx]
        pixel = pixel / pixel.mean() if pixel.size else pixel
    return Samples(
        xy=xy,
        up=up,
        latitude=latitude,
        sqrt_up=np.sqrt(2 * weight * pixel),
        sqrt_latitude=np.sqrt(2 * (1 - weight) * pixel),
        weight=pixel,
    )


def centred_vfov(camera: Camera) -> float:
    """Vertical field of view about the principal point, radians.

    The angle between the rays through ``(cx, cy − H/2)`` and ``(cx, cy + H/2)``: the
    pinhole's ``2·atan(H / (2 fy))``, the ``vfov`` of :meth:`UnifiedSpherical.from_fov`
    and ``H / fy`` for an equirectangular camera. This is the ``vfov`` whose standard
    error :func:`calibrate` reports. NaN if a ray does not exist (outside a fisheye's
    image circle).

    Parameters
    ----------
    camera : Pinhole, UnifiedSpherical or Equirectangular

    Returns
    -------
    float
        Radians.
    """
    if not isinstance(camera, (Pinhole, UnifiedSpherical, Equirectangular)):
        raise InvalidTypeError(
            f"camera must be a Pinhole, UnifiedSpherical or Equirectangular; "
            f"got {type(camera).__name__}"
        )
    xy = np.array(
        [[camera.cx, camera.cy - camera.height / 2], [camera.cx, camera.cy + camera.height / 2]]
    )
    with np.errstate(all="ignore"):
        rays, valid = camera._unproject(xy)
    if not valid.all():
        return math.nan
    cos = float(np.clip(rays[0] @ rays[1], -1.0, 1.0))
    sin = float(np.linalg.norm(np.cross(rays[0], rays[1])))
    return math.atan2(sin, cos)


def _vfov(problem: Problem, theta: F64) -> float:
    return centred_vfov(problem.camera(theta))


def _stderr(problem: Problem, theta: F64, covariance: F64) -> dict[str, float]:
    names = problem.names
    var = {name: float(covariance[i, i]) for i, name in enumerate(names)}
    values = problem.unpack(theta)
    out = {"roll": math.sqrt(var["roll"]), "pitch": math.sqrt(var["pitch"])}
    if problem.separate_focals:
        out["fx"] = values["fx"] * math.sqrt(var["log_fx"])
        out["fy"] = values["fy"] * math.sqrt(var["log_fy"])
    else:
        out["focal"] = values["fx"] * math.sqrt(var["log_focal"])
    for name in ("cx", "cy", "xi"):
        if name in var:
            out[name] = math.sqrt(var[name])
    # vfov by the delta method
    grad = np.zeros(problem.size)
    focal = names.index("log_fy" if problem.separate_focals else "log_focal")
    if problem.model == "pinhole":
        # vfov = 2 atan(H / (2 fy)): ∂vfov/∂log fy = −2 t / (1 + t²), t = H / (2 fy)
        t = problem.height / (2.0 * values["fy"])
        grad[focal] = -2.0 * t / (1.0 + t * t)
    elif problem.model == "equirectangular":
        # vfov = H / fy
        grad[focal] = -problem.height / values["fy"]
    else:
        for i in range(problem.size):
            step = 1e-6 * max(1.0, abs(float(theta[i])))
            plus, minus = theta.copy(), theta.copy()
            plus[i] += step
            minus[i] -= step
            grad[i] = (_vfov(problem, plus) - _vfov(problem, minus)) / (2 * step)
    if np.isinf(covariance).any():
        out["vfov"] = math.inf
    else:
        out["vfov"] = math.sqrt(max(0.0, float(grad @ covariance @ grad)))
    return {name: out[name] for name in _stderr_names(problem)}


def _covariance(jac: F64, cost: float, size: int) -> tuple[F64, bool]:
    m = jac.shape[0]
    # eigen-decomposition of the small JᵀJ (a tall SVD is slow with threaded BLAS)
    eigenvalues, vectors = np.linalg.eigh(jac.T @ jac)
    if m < size or not eigenvalues[0] > 1e-20 * eigenvalues[-1]:
        return np.full((size, size), np.inf), False
    variance = 2.0 * cost / max(m - size, 1)
    covariance: F64 = (vectors / eigenvalues) @ vectors.T * variance
    return covariance, True


def calibrate(
    field: PerspectiveField,
    model: Model = "pinhole",
    *,
    estimate_principal_point: bool = True,
    separate_focals: bool = False,
    weights: ArrayLike | None = None,
    mask: ArrayLike | None = None,
    loss: Loss = "huber",
    loss_scale: float = DEFAULT_LOSS_SCALE,
    initial: Camera | None = None,
    max_pixels: int | None = DEFAULT_MAX_PIXELS,
    weight: float = 0.5,
    max_iterations: int = 200,
) -> CalibrationResult:
    """Estimate a camera from its Perspective Field.

    Parameters
    ----------
    field : PerspectiveField
        An image field: ``up (H, W, 2)``, ``latitude (H, W)`` in radians, ``valid``.
        float32 or float64 (the fit runs in float64).
    model : {"pinhole", "unified", "equirectangular"}, optional
        Camera model to fit. ``"unified"`` also estimates ξ ≥ 0.
    estimate_principal_point : bool, optional
        Estimate ``cx, cy`` (default). When False they are held at ``initial``'s
        principal point, or at the image centre ``(W/2, H/2)`` (the "no centre shift"
        variant). For ``"equirectangular"`` only ``cy`` is ever estimated: a shift of
        ``cx`` is a rotation of the camera about its own vertical axis and changes
        nothing in the field, so ``cx`` stays fixed (``roll`` and ``pitch`` are relative
        to that ``cx``).
    separate_focals : bool, optional
        Estimate ``fx`` and ``fy`` separately (default: one focal, square pixels).
    weights : array_like, shape (H, W), optional
        Per-pixel weights ``≥ 0`` (e.g. a network's confidences), normalised to mean 1
        over the used pixels; pixels of weight 0 are not used.
    mask : array_like of bool, shape (H, W), optional
        Use only pixels where True (and valid).
    loss : {"huber", "linear", "soft_l1", "cauchy", "arctan"}, optional
        Robust loss of :func:`scipy.optimize.least_squares` (default Huber).
    loss_scale : float, optional
        Angle error in radians where the robust loss starts to down-weight (scipy's
        ``f_scale``; default 3°). Ignored for ``loss="linear"``.
    initial : Camera, optional
        Start here instead of the closed-form initialisation (e.g. a network's guess);
        a Pinhole may start a unified fit (ξ = 0). Same size as the field.
    max_pixels : int or None, optional
        Residuals are computed on a regular grid of at most this many usable pixels
        (every ``s``-th row and column, starting at ``s // 2``; ``s`` is the first
        stride, counting up from ``⌊√(n / max_pixels)⌋`` for ``n`` usable pixels, whose
        grid holds at most ``max_pixels`` usable pixels); None uses every usable pixel.
    weight : float, optional
        ``λ`` in ``[0, 1]``: the weight of the up-vector residuals against the
        latitude residuals (``1 − λ``), as in the paper's loss (0.5).
    max_iterations : int, optional
        Cap on residual evaluations, per parameter (scipy's ``max_nfev / P``).

    Returns
    -------
    CalibrationResult
        The camera, convergence report, cost, covariance and standard errors.
        Non-convergence and fields with too few usable pixels give
        ``success = False`` with a message, never an exception.

    Raises
    ------
    InvalidTypeError
        ``field`` is not a PerspectiveField, ``mask`` not boolean, ``initial`` not a
        supported camera.
    InvalidInputError
        Unknown ``model`` or ``loss``, shapes that do not match the field, negative or
        non-finite weights, ``weight`` outside ``[0, 1]``, bad ``max_pixels``.

    Notes
    -----
    Residuals, two per sampled pixel ``i`` of weight ``w_i``:
    ``√(2λ w_i) · ∠(u_i, û_i)`` (signed angle between the observed and predicted up
    vectors) and ``√(2(1−λ) w_i) · (φ̂_i − φ_i)``; at ``λ = 0.5`` each is an angle
    error in radians. Unknowns: roll, pitch (unbounded, mapped back to
    ``pitch ∈ [−π/2, π/2]``), log focal, ``cx, cy`` and ξ (bounded ``≥ 0``).
    Every model has closed-form residuals and an analytic Jacobian (tested against the
    generic field kernel and finite differences).

    The start is the best (lowest robust cost) of: the latitude closed form (the
    image of the absolute conic and the horizon line from one linear system, exact on
    clean fields, principal point included), the vertical vanishing point (the
    least-squares meeting point of the up lines, SVD) with the focal fitted to the
    latitudes, and the paper's heuristic. Unified fits start from the pinhole estimate
    for several ξ; equirectangular fits solve ``sin φ = r·a`` for ``a`` on a grid of
    focals. See ``docs/calibration.md``.

    References
    ----------
    L. Jin et al., "Perspective Fields for Single Image Camera Calibration", CVPR 2023.

    Examples
    --------
    >>> import math, pfields as pf
    >>> cam = pf.Pinhole.from_degrees(320, 240, vfov_deg=70, roll_deg=10, pitch_deg=-20,
    ...                               cx=150.0, cy=130.0)
    >>> res = pf.calibrate(pf.perspective_field(cam))
    >>> res.success, round(math.degrees(res.camera.pitch), 6), round(res.camera.cx, 6)
    (True, -20.0, 150.0)
    """
    from scipy.optimize import least_squares

    start = time.perf_counter()
    f = _check_field(field)
    if model not in MODELS:
        raise InvalidInputError(f"model must be one of {MODELS}; got {model!r}")
    if loss not in _LOSSES:
        raise InvalidInputError(f"loss must be one of {_LOSSES}; got {loss!r}")
    scale = check_finite("loss_scale", loss_scale)
    if scale <= 0:
        raise InvalidInputError(f"loss_scale must be > 0 radians; got {scale:g}")
    lam = check_finite("weight", weight)
    if not 0 <= lam <= 1:
        raise InvalidInputError(f"weight must lie in [0, 1]; got {lam:g}")
    if max_pixels is not None and (
        isinstance(max_pixels, bool) or not isinstance(max_pixels, int) or max_pixels < 1
    ):
        raise InvalidInputError(f"max_pixels must be a positive int or None; got {max_pixels!r}")
    if (
        isinstance(max_iterations, bool)
        or not isinstance(max_iterations, int)
        or max_iterations < 1
    ):
        raise InvalidInputError(f"max_iterations must be a positive int; got {max_iterations!r}")
    w = _check_weights("weights", weights, f.shape)
    m = _check_mask(mask, f.shape)
    guess = _check_initial(initial, model, f)
    h, wd = f.shape
    if guess is not None:
        cx0, cy0 = float(guess.cx), float(guess.cy)
    else:
        cx0, cy0 = wd / 2.0, h / 2.0
    problem = Problem(
        model=model,
        width=wd,
        height=h,
        separate_focals=bool(separate_focals),
        estimate_cx=bool(estimate_principal_point) and model != "equirectangular",
        estimate_cy=bool(estimate_principal_point),
        cx=cx0,
        cy=cy0,
    )
    samples = _samples(f, w, m, max_pixels, lam)
    n = samples.count
    if n == 0:
        return _failure(
            problem,
            "no usable pixels: the field is invalid everywhere (or masked / zero weight)",
            start,
            num_pixels=0,
            initial=guess,
        )
    if 2 * n < problem.size + 1:
        return _failure(
            problem,
            f"too few usable pixels ({n}) to estimate {problem.size} parameters",
            start,
            num_pixels=n,
            initial=guess,
        )

    if guess is not None:
        theta0 = problem.pack_camera(guess)
    else:
        with np.errstate(all="ignore"):  # degenerate candidates are dropped, not reported
            starts = candidates(problem, samples, loss, scale)
        if not starts:
            return _failure(
                problem,
                "no initial guess: the field is degenerate (e.g. constant latitude)",
                start,
                num_pixels=n,
                initial=None,
            )
        theta0 = starts[0]
    initial_camera = problem.camera(theta0)

    kernel = _KERNELS[model]

    def fun(theta: F64) -> F64:
        return kernel(problem, samples, theta)[0]

    def jac(theta: F64) -> F64:
        return cast(F64, kernel(problem, samples, theta, jacobian=True)[1])

    low, high = problem.bounds()
    theta0 = np.clip(theta0, low, high)
    with np.errstate(all="ignore"):
        solution = least_squares(
            fun,
            theta0,
            jac=jac,
            bounds=(low, high),
            method="trf",
            loss=loss,
            f_scale=scale,
            x_scale="jac",
            ftol=_TOLERANCE,
            xtol=_TOLERANCE,
            gtol=_TOLERANCE,
            max_nfev=max_iterations * problem.size,
        )
    theta = np.asarray(solution.x, dtype=np.float64)
    finite = bool(np.isfinite(theta).all()) and math.isfinite(float(solution.cost))
    if not finite:
        return _failure(
            problem,
            "the solver diverged to non-finite parameters",
            start,
            num_pixels=n,
            initial=initial_camera,
        )
    camera = problem.camera(theta)
    covariance, determined = _covariance(
        np.asarray(solution.jac), float(solution.cost), problem.size
    )
    covariance.setflags(write=False)
    message = str(solution.message)
    success = bool(solution.status > 0) and determined
    if solution.status <= 0:
        message = f"did not converge: {message}"
    if not determined:
        message += "; the field does not determine every parameter (singular Jacobian)"
    cost = robust_cost(np.asarray(solution.fun), loss, scale)
    return CalibrationResult(
        camera=camera,
        success=success,
        message=message,
        cost=cost,
        iterations=int(solution.njev if solution.njev is not None else solution.nfev),
        nfev=int(solution.nfev),
        covariance=covariance,
        parameter_names=problem.names,
        stderr=_stderr(problem, theta, covariance),
        num_pixels=n,
        initial_camera=initial_camera,
        elapsed=time.perf_counter() - start,
    )
