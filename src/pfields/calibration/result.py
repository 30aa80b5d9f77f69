"""What [`calibrate`][pfields.calibrate] returns: the camera, the report, the uncertainty."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cameras import Camera, dict_from_camera
from .base import ModelCalibration
from .problem import F64, Problem

__all__ = ["CalibrationResult", "failure", "standard_errors", "stderr_names"]


@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """What [`calibrate`][pfields.calibrate] found, and how sure it is.

    Attributes
    ----------
    camera : Camera or None
        The estimated camera (angles in radians, lengths in pixels), roll in
        ``(−π, π]``, pitch in ``[−π/2, π/2]``. ``None`` only when no estimate could be
        formed (no usable pixels, no initial guess).
    success : bool
        The solver converged to finite parameters that the field determines (a
        non-singular Hessian).
    message : str
        What happened, in words, followed by the ``warnings``.
    cost : float
        Final robust cost ``0.5 · Σ ρ(r²)`` over the residuals (scipy's convention; the
        priors' terms not included); NaN when nothing was solved.
    iterations : int
        Solver iterations (Jacobian evaluations).
    nfev : int
        Residual evaluations.
    covariance : ndarray, shape (P, P)
        Covariance of the parameters, in the order of ``parameter_names`` and their
        units: the sandwich ``H⁻¹ B H⁻¹`` of the robust fit, with ``B`` from the residuals'
        estimated *spatial* covariance, so that it stays honest when neighbouring pixels
        err alike (see [`pfields.calibration.uncertainty`][pfields.calibration.uncertainty]);
        with priors, the posterior's; plus ``held_covariance``, what the held parameters'
        spread adds (``calibrate(..., held_spread=...)``). It tends to
        ``held_covariance`` on exact fields. ``inf`` where the field does not determine
        the parameters.
    parameter_names : tuple of str
        The estimated parameters: ``roll``, ``pitch`` (radians), ``log_focal`` (or
        ``log_fx``, ``log_fy``; natural log of pixels), ``cx``, ``cy`` (pixels, when
        estimated), then the model's own estimated parameters (``xi`` of the unified
        model, ...).
    stderr : dict of str to float
        Standard errors from ``covariance``: ``roll``, ``pitch``, ``vfov`` (radians; the
        vfov of [`pfields.centered_vfov`][pfields.centered_vfov]), ``focal`` or ``fx``,
        ``fy`` (pixels), ``cx``, ``cy`` (pixels, when estimated) and the model's own
        estimated parameters.
    pixel_count : int
        Number of pixels the residuals were computed on.
    initial_camera : Camera or None
        Where the solver started.
    elapsed : float
        Wall time of the call in seconds.
    warnings : tuple of str
        What the field does not determine well, in words: the horizon outside the image,
        the vertical vanishing point inside it, a narrow field of view, weakly determined
        or strongly correlated parameters, own parameters that are not significant, a
        field that is not the fitted model's (a pinhole fitted to a fisheye), residuals
        correlated over most of the image. Also appended to ``message``.
    condition_number : float
        Of the Hessian ``H`` scaled to a unit diagonal: 1 when the parameters are
        determined independently of each other, large when some combination is not
        (``inf`` when singular).
    correlation : ndarray, shape (P, P)
        Correlations of the parameters (``covariance`` scaled to a unit diagonal; NaN
        where a variance is 0 or infinite), in the order of ``parameter_names``.
    correlation_length : float
        Pixels over which the residuals are correlated (the lag at which their
        correlation falls below 0.05; 0 for independent residuals).
    effective_pixels : float
        How many independent pixels the ``pixel_count`` correlated ones are worth.
    priors : dict of str to (float, float)
        The priors used, ``name → (mean, sigma)``: the call's and the model's declared
        ones (``Parameter.prior``, e.g. the thin-prism terms).
    unseparated : tuple of str
        The estimated parameters the field cannot separate from each other: those taking
        part in a direction of ``H`` (scaled to a unit diagonal) that the field does not
        determine (an eigenvalue below 1e-10 of the largest;
        [`unseparated`][pfields.calibration.uncertainty.unseparated]). Empty when every
        parameter is determined; otherwise ``warnings`` names them with the condition
        number, and a prior on one of them (``priors=``) or holding it (``estimate=``)
        separates the rest.
    held : dict of str to float
        The model's own parameters the fit did not estimate, at the values it held them
        (their defaults, or ``initial``'s): what the field was assumed to have — e.g. the
        Brown–Conrady ``k3``–``k6`` and thin-prism ``s1``–``s4`` at 0 by default. A real
        lens with such terms biases the fit by what the estimated terms cannot absorb,
        which ``held_covariance`` takes into the covariance (docs/calibration.md, the
        default estimate sets).
    held_spread : dict of str to float
        ``τ``: the spread, in its unit, assumed for each held parameter that widens the
        covariance (``calibrate``'s ``held_spread``; by default each one's declared prior
        or the root mean square offset over its typical range,
        [`pfields.calibration.held`][pfields.calibration.held]). Empty with
        ``held_spread=None``.
    held_sensitivity : ndarray, shape (P, K)
        ``S = ∂θ̂/∂h₀``: how far each estimated parameter (rows, as ``parameter_names``)
        moves per unit of each held value of ``held_spread`` (columns, in its order), to
        first order. A lens whose held parameters are ``h`` instead of ``held``'s ``h₀``
        biases the estimate by ``S (h₀ − h)``.
    held_covariance : ndarray, shape (P, P)
        The held parameters' share of ``covariance``: the plain sandwich (what
        ``held_spread=None`` reports) is ``covariance − held_covariance``. It is
        ``Σ' − Σ + S (M + m mᵀ) Sᵀ``: the posterior mean square of the bias
        ``S (h₀ − h)`` given what the residuals reveal of the held terms (``N(m, M)``, the
        prior ``held_spread``), and the sandwich ``Σ'`` of the residuals with the held
        columns' best fit taken out in place of the plain ``Σ`` (the misfit counted once;
        [`pfields.calibration.held`][pfields.calibration.held]). Zeros when nothing
        widens.
    held_offset : dict of str to float
        ``m``: what the residuals reveal of each widening held parameter's offset from its
        held value (the posterior mean of ``h − h₀``, in its unit; 0 where the residuals
        show nothing of it, e.g. a term the estimated ones absorb). ``held + held_offset``
        is the lens the residuals point to; the estimate itself is that of ``held``.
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
    pixel_count: int
    initial_camera: Camera | None
    elapsed: float
    warnings: tuple[str, ...] = ()
    condition_number: float = math.nan
    correlation: NDArray[np.float64] = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))
    correlation_length: float = 0.0
    effective_pixels: float = 0.0
    priors: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    unseparated: tuple[str, ...] = ()
    held: dict[str, float] = dataclasses.field(default_factory=dict)
    held_spread: dict[str, float] = dataclasses.field(default_factory=dict)
    held_sensitivity: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.zeros((0, 0))
    )
    held_covariance: NDArray[np.float64] = dataclasses.field(
        default_factory=lambda: np.zeros((0, 0))
    )
    held_offset: dict[str, float] = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """Every attribute as plain Python values (cameras as ``dict_from_camera``)."""
        return {
            "camera": None if self.camera is None else dict_from_camera(self.camera),
            "success": self.success,
            "message": self.message,
            "cost": self.cost,
            "iterations": self.iterations,
            "nfev": self.nfev,
            "covariance": self.covariance.tolist(),
            "parameter_names": list(self.parameter_names),
            "stderr": dict(self.stderr),
            "pixel_count": self.pixel_count,
            "initial_camera": None
            if self.initial_camera is None
            else dict_from_camera(self.initial_camera),
            "elapsed": self.elapsed,
            "warnings": list(self.warnings),
            "condition_number": self.condition_number,
            "correlation": self.correlation.tolist(),
            "correlation_length": self.correlation_length,
            "effective_pixels": self.effective_pixels,
            "priors": {k: list(v) for k, v in self.priors.items()},
            "unseparated": list(self.unseparated),
            "held": dict(self.held),
            "held_spread": dict(self.held_spread),
            "held_sensitivity": self.held_sensitivity.tolist(),
            "held_covariance": self.held_covariance.tolist(),
            "held_offset": dict(self.held_offset),
        }


def stderr_names(problem: Problem) -> list[str]:
    """Keys of ``CalibrationResult.stderr`` for a problem."""
    names = ["roll", "pitch", "vfov"]
    names += ["fx", "fy"] if problem.separate_focals else ["focal"]
    names += [n for n in ("cx", "cy") if n in problem.names]
    names += list(problem.own)
    return names


def failure(
    problem: Problem,
    message: str,
    start: float,
    *,
    pixel_count: int,
    initial: Camera | None,
    priors: dict[str, tuple[float, float]] | None = None,
    iterations: int = 0,
    nfev: int = 0,
) -> CalibrationResult:
    """The result of a calibration that could not run, or ended without a usable fit.

    ``iterations`` and ``nfev`` count the Jacobian and residual evaluations spent (0 when
    nothing ran).
    """
    p = problem.size
    covariance = np.full((p, p), np.inf)
    covariance.setflags(write=False)
    correlation = np.full((p, p), np.nan)
    correlation.setflags(write=False)
    return CalibrationResult(
        camera=initial,
        success=False,
        message=message,
        cost=math.nan,
        iterations=iterations,
        nfev=nfev,
        covariance=covariance,
        parameter_names=problem.names,
        stderr=dict.fromkeys(stderr_names(problem), math.inf),
        pixel_count=pixel_count,
        initial_camera=initial,
        elapsed=time.perf_counter() - start,
        condition_number=math.inf,
        correlation=correlation,
        priors=dict(priors or {}),
        held=dict(problem.fixed),
        held_sensitivity=np.zeros((p, 0)),
        held_covariance=np.zeros((p, p)),
    )


def standard_errors(
    plugin: ModelCalibration, problem: Problem, theta: F64, covariance: F64
) -> dict[str, float]:
    """Standard errors in the units of ``CalibrationResult.stderr``."""
    names = problem.names
    var = {name: max(0.0, float(covariance[i, i])) for i, name in enumerate(names)}
    values = problem.unpack(theta)
    out = {"roll": math.sqrt(var["roll"]), "pitch": math.sqrt(var["pitch"])}
    if problem.separate_focals:
        out["fx"] = values["fx"] * math.sqrt(var["log_fx"])
        out["fy"] = values["fy"] * math.sqrt(var["log_fy"])
    else:
        out["focal"] = values["fx"] * math.sqrt(var["log_focal"])
    for name in ("cx", "cy", *problem.own):
        if name in var:
            out[name] = math.sqrt(var[name])
    # vfov by the delta method
    if np.isinf(covariance).any():
        out["vfov"] = math.inf
    else:
        grad = plugin.vfov_gradient(problem, theta)
        variance = float(grad @ covariance @ grad)  # NaN when the gradient is unknown
        out["vfov"] = math.sqrt(max(0.0, variance)) if math.isfinite(variance) else math.nan
    return {name: out[name] for name in stderr_names(problem)}
