"""Calibration results for people: degrees and pixels with standard errors."""

from __future__ import annotations

import math
from typing import Any

from ..cameras import IntrinsicCamera, centered_vfov, dict_from_camera
from .result import CalibrationResult

__all__ = ["report"]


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
        lists the names that were held fixed.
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
    return out
