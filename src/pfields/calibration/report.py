"""Calibration results for people: degrees and pixels with standard errors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..cameras import IntrinsicCamera, centered_vfov, dict_from_camera
from .result import CalibrationResult

__all__ = ["assumed", "report", "widening"]


def report(result: CalibrationResult) -> dict[str, Any]:
    """Camera values in degrees and pixels, with standard errors, as plain data.

    Returns
    -------
    dict
        ``success``, ``message``, ``model``, ``pixel_count``, ``cost``, ``iterations``,
        ``elapsed_ms``, ``camera`` ([`pfields.dict_from_camera`][pfields.dict_from_camera]) and two
        dicts keyed
        alike, ``values`` and ``stderr``: ``roll_deg``, ``pitch_deg``, ``vfov_deg``
        ([`pfields.centered_vfov`][pfields.centered_vfov]), ``focal`` (or ``fx``, ``fy``), ``cx``,
        ``cy``
        (pixels; stderr 0 when held fixed) and the model's own parameters; ``fixed``
        lists the names that were held fixed. What the fit assumed: ``held``, the model's
        own parameters it held and their values (``result.held``); ``held_spread``, the
        spread of those that widen the standard errors (``result.held_spread``);
        ``widening``, keyed as ``stderr`` for the estimated parameters (``vfov_deg``
        left out), how many times the held parameters' share makes each standard error
        (``√(covariance_ii / (covariance − held_covariance)_ii)``, 1 without one); and
        ``assumed``, that in a sentence ("" when nothing was held).
    """
    cam = result.camera
    out: dict[str, Any] = {
        "success": result.success,
        "message": result.message,
        "model": None if cam is None else cam.model,
        "pixel_count": result.pixel_count,
        "cost": result.cost,
        "iterations": result.iterations,
        "elapsed_ms": 1000.0 * result.elapsed,
    }
    stderr = result.stderr
    values: dict[str, float | None] = {}
    errors: dict[str, float | None] = {}

    def put(name: str, value: float | None, error: float | None) -> None:
        values[name] = value
        errors[name] = error

    deg = math.degrees
    if isinstance(cam, IntrinsicCamera):
        put("roll_deg", deg(cam.roll), deg(stderr["roll"]))
        put("pitch_deg", deg(cam.pitch), deg(stderr["pitch"]))
        put("vfov_deg", deg(centered_vfov(cam)), deg(stderr["vfov"]))
        if "focal" in stderr:
            put("focal", cam.fy, stderr["focal"])
        else:
            put("fx", cam.fx, stderr["fx"])
            put("fy", cam.fy, stderr["fy"])
        put("cx", cam.cx, stderr.get("cx", 0.0))
        put("cy", cam.cy, stderr.get("cy", 0.0))
        for p in cam.parameters:
            put(p.name, float(getattr(cam, p.name)), stderr.get(p.name, 0.0))
        out["camera"] = dict_from_camera(cam)
    else:
        out["camera"] = None
    out["values"] = values
    out["stderr"] = errors
    out["fixed"] = [n for n in values if not n.endswith("_deg") and n not in stderr]
    out["held"] = dict(result.held)
    out["held_spread"] = dict(result.held_spread)
    out["widening"] = widening(result)
    out["assumed"] = assumed(result, out["widening"])
    return out


def _key(name: str) -> str:
    """The ``report`` key of a parameter of ``CalibrationResult.parameter_names``."""
    if name in ("roll", "pitch"):
        return f"{name}_deg"
    if name.startswith("log_"):
        return "focal" if name == "log_focal" else name[4:]
    return name


def widening(result: CalibrationResult) -> dict[str, float]:
    """How many times the held parameters' share makes each estimated standard error.

    Keyed as ``report``'s ``stderr`` (``roll_deg``, ``focal``, ``cx``, the own
    parameters, ...): ``√(C_ii / (C − C_held)_ii)`` with ``C`` the result's covariance and
    ``C_held`` its ``held_covariance`` (a ratio of standard errors in any unit: the
    focal's is that of the log focal); ``inf`` where the held share is all of it (an
    exact fit; a total variance a little below 0 there, rounding, counts as 0), NaN where
    the covariance is not finite. Below 1 where the residuals
    explain by the held terms a misfit that the plain sandwich counts as noise
    ([`pfields.calibration.held`][pfields.calibration.held]).
    """
    total = np.diagonal(result.covariance)
    held = result.held_covariance
    share = np.diagonal(held) if held.shape == result.covariance.shape else np.zeros_like(total)
    out = {}
    for name, t, s in zip(result.parameter_names, total, share, strict=True):
        plain = float(t - s)
        if not math.isfinite(t):
            ratio = math.nan
        elif s == 0:
            ratio = 1.0
        else:
            # a variance at rounding level may come out a little below 0 (an exact fit)
            ratio = math.sqrt(max(t, 0.0) / plain) if plain > 0 else math.inf
        out[_key(name)] = ratio
    return out


def assumed(result: CalibrationResult, factors: dict[str, float]) -> str:
    """The held parameters and what their spread does to the standard errors, in words."""
    if not result.held:
        return ""
    values = ", ".join(f"{k} = {v:g}" for k, v in result.held.items())
    text = f"the fit assumed {values} (held)"
    if not result.held_spread:
        return text + "; the standard errors take these values as exact"
    spreads = ", ".join(f"{k} ± {v:.2g}" for k, v in result.held_spread.items())
    grown = ", ".join(
        f"{k.removesuffix('_deg')} ×{f:.2f}" for k, f in factors.items() if math.isfinite(f)
    )
    if not grown:
        return f"{text}; their spread ({spreads}) is all of the standard errors"
    return f"{text}; their spread ({spreads}) widens the standard errors: {grown}"
