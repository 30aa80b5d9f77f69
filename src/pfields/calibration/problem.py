"""The least-squares problem: parameter vectors, pixel samples and generic residuals.

Parameter vector ``θ`` (the order of ``Problem.names``)::

    roll, pitch            radians (unbounded; mapped back to pitch ∈ [−π/2, π/2])
    log_focal              natural log of the focal in pixels (or log_fx, log_fy)
    cx, cy                 pixels (only those estimated)
    own parameters         the model's own (e.g. xi), those estimated, in declared order

Residuals, two per sampled pixel ``i`` with weight ``w_i``::

    √(2λ w_i) · ∠(u_obs, u_pred)       signed angle from the observed to the predicted up
    √(2(1−λ) w_i) · (φ_pred − φ_obs)   latitude difference

so that at ``λ = 0.5`` and unit weights a residual is the plain angle error in radians.
Any model with focal lengths and a principal point ([`IntrinsicCamera`][pfields.IntrinsicCamera])
gets residuals through ``generic_residuals`` (the fields of the camera itself); a
model's calibration plugin may replace them with closed forms and an analytic Jacobian.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..cameras import IntrinsicCamera, Parameter
from ..errors import PFieldsError
from ..fields import perspective_at
from ..limits import EXTENT_LIMIT, FOCAL_LIMIT

__all__ = [
    "F64",
    "INVISIBLE_RESIDUAL",
    "Problem",
    "Samples",
    "generic_residuals",
    "masked_residuals",
    "normalise_angles",
    "robust_cost",
    "signed_angle",
]

F64 = NDArray[np.float64]

#: Residual given to a pixel the trial camera cannot see (a constant: no gradient).
INVISIBLE_RESIDUAL = math.pi


@dataclasses.dataclass(frozen=True)
class Samples:
    """The sampled pixels: positions, observations, residual weights and their grid.

    Attributes
    ----------
    xy : ndarray, shape (N, 2)
        Pixel positions.
    up : ndarray, shape (N, 2)
        Observed unit up vectors.
    latitude : ndarray, shape (N,)
        Observed latitudes, radians.
    sqrt_up, sqrt_latitude : ndarray, shape (N,)
        ``√(2 λ w_i)`` and ``√(2 (1 − λ) w_i)``, the residuals' weights.
    weight : ndarray, shape (N,)
        Normalised pixel weights (mean 1).
    grid : ndarray of int, shape (N, 2), optional
        ``(row, column)`` of each sample on the regular sampling grid (every ``stride``-th
        pixel), which the estimate of the residuals' spatial correlation needs; None when
        the samples are not on a grid (then residuals count as independent).
    grid_shape : (int, int), optional
        Rows and columns of that grid.
    stride : int, optional
        Pixels between neighbouring grid points.
    warm : dict
        The generic route's last rays of these samples, by model: the start of the next
        unprojection, and the residuals of its last few parameter vectors
        (``calibration.implicit``); not part of the samples' value.
    """

    xy: F64
    up: F64
    latitude: F64
    sqrt_up: F64
    sqrt_latitude: F64
    weight: F64
    grid: NDArray[np.intp] | None = None
    grid_shape: tuple[int, int] | None = None
    stride: int = 1
    warm: dict[object, object] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    @property
    def count(self) -> int:
        """Number of sampled pixels."""
        return int(self.latitude.shape[0])

    @functools.cached_property
    def x(self) -> F64:
        """Pixel x positions, contiguous ``(N,)``."""
        return np.ascontiguousarray(self.xy[:, 0])

    @functools.cached_property
    def y(self) -> F64:
        """Pixel y positions, contiguous ``(N,)``."""
        return np.ascontiguousarray(self.xy[:, 1])

    @functools.cached_property
    def up_x(self) -> F64:
        """Observed up vectors' x components, contiguous ``(N,)``."""
        return np.ascontiguousarray(self.up[:, 0])

    @functools.cached_property
    def up_y(self) -> F64:
        """Observed up vectors' y components, contiguous ``(N,)``."""
        return np.ascontiguousarray(self.up[:, 1])


@dataclasses.dataclass(frozen=True)
class Problem:
    """What is estimated and what is held fixed, for one camera model.

    Attributes
    ----------
    model : type of IntrinsicCamera
        The camera model fitted.
    width, height : int
        Image size in pixels.
    separate_focals : bool
        ``fx`` and ``fy`` estimated separately (else one focal, square pixels).
    estimate_cx, estimate_cy : bool
        Which principal-point coordinates are estimated.
    cx, cy : float
        Their fixed values when not estimated, pixels.
    own : tuple of str
        The model's own parameters that are estimated, in declared order.
    fixed : mapping of str to float
        Values of the model's own parameters that are not estimated.
    """

    model: type[IntrinsicCamera]
    width: int
    height: int
    separate_focals: bool
    estimate_cx: bool
    estimate_cy: bool
    cx: float
    cy: float
    own: tuple[str, ...] = ()
    fixed: Mapping[str, float] = dataclasses.field(default_factory=dict)
    _cameras: dict[bytes, IntrinsicCamera] = dataclasses.field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in the order of ``θ``."""
        names = ["roll", "pitch"]
        names += ["log_fx", "log_fy"] if self.separate_focals else ["log_focal"]
        if self.estimate_cx:
            names.append("cx")
        if self.estimate_cy:
            names.append("cy")
        names += self.own
        return tuple(names)

    @property
    def size(self) -> int:
        """Number of parameters."""
        return len(self.names)

    @property
    def own_start(self) -> int:
        """Index in ``θ`` of the first own parameter."""
        return self.size - len(self.own)

    def parameter(self, name: str) -> Parameter:
        """The declaration of one of the model's own parameters."""
        for p in self.model.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @functools.cached_property
    def own_domains(self) -> tuple[tuple[str, float, float], ...]:
        """``(name, low, high)`` of each estimated own parameter: its enforced domain."""
        return tuple((name, *self.parameter(name).domain) for name in self.own)

    def bounds(self) -> tuple[F64, F64]:
        """Lower and upper bounds of ``θ`` (the focals' and own parameters' domains)."""
        low = np.full(self.size, -np.inf)
        high = np.full(self.size, np.inf)
        sizes = (
            (self.width, self.height) if self.separate_focals else (max(self.width, self.height),)
        )
        for k, size in enumerate(sizes, start=2):  # the focals' domain (pfields.limits)
            low[k], high[k] = math.log(size / (2 * EXTENT_LIMIT)), math.log(FOCAL_LIMIT)
        for k, (_, lo, hi) in enumerate(self.own_domains, start=self.own_start):
            low[k], high[k] = lo, hi
        return low, high

    def raw(self, theta: F64) -> dict[str, float]:
        """``θ`` as named camera values, roll and pitch not normalised.

        Focals in pixels; angles as they stand, so that derivatives stay continuous; the
        model's own parameters clipped to their domains, fixed ones at their values.
        """
        out = {"roll": float(theta[0]), "pitch": float(theta[1]), "fx": math.exp(float(theta[2]))}
        k = 3
        if self.separate_focals:
            out["fy"] = math.exp(float(theta[3]))
            k = 4
        else:
            out["fy"] = out["fx"]
        out["cx"], out["cy"] = self.cx, self.cy
        if self.estimate_cx:
            out["cx"] = float(theta[k])
            k += 1
        if self.estimate_cy:
            out["cy"] = float(theta[k])
            k += 1
        for name, low, high in self.own_domains:  # the enforced range (PARAMETER_LIMIT)
            out[name] = min(max(low, float(theta[k])), high)
            k += 1
        out.update(self.fixed)
        return out

    def unpack(self, theta: F64) -> dict[str, float]:
        """``θ`` as named camera values (focals in pixels, angles normalised)."""
        out = self.raw(theta)
        out["roll"], out["pitch"] = normalise_angles(out["roll"], out["pitch"])
        return out

    @classmethod
    def of(
        cls,
        model: type[IntrinsicCamera],
        width: int,
        height: int,
        *,
        separate_focals: bool,
        estimate_principal_point: bool,
        cx: float,
        cy: float,
        own: tuple[str, ...],
        fixed: Mapping[str, float],
    ) -> Problem:
        """The problem of a fit: the principal point estimated unless a model's gauge."""
        return cls(
            model=model,
            width=width,
            height=height,
            separate_focals=bool(separate_focals),
            estimate_cx=bool(estimate_principal_point) and "cx" not in model.gauge_parameters,
            estimate_cy=bool(estimate_principal_point) and "cy" not in model.gauge_parameters,
            cx=cx,
            cy=cy,
            own=own,
            fixed=fixed,
        )

    def camera(self, theta: F64) -> IntrinsicCamera:
        """The camera of a parameter vector.

        The last two are kept (by ``θ``): a solver evaluates the same ``θ`` again (a trial,
        then its Jacobian; the solution, then its standard errors and diagnostics), and
        the camera's cached terms (a distortion model's map and domain) come with it.
        """
        key = np.asarray(theta, dtype=np.float64).tobytes()
        camera = self._cameras.get(key)
        if camera is None:
            camera = self.camera_of(self.unpack(theta))
            if len(self._cameras) >= 2:
                del self._cameras[next(iter(self._cameras))]
            self._cameras[key] = camera
        return camera

    def camera_of(self, v: Mapping[str, Any]) -> Any:
        """The camera of named values (numbers, or ``(B,)`` arrays for a batch)."""
        own = {p.name: v[p.name] for p in self.model.parameters}
        model: Any = self.model  # subclasses declare roll and pitch
        return model(
            self.width,
            self.height,
            v["fx"],
            v["fy"],
            v["cx"],
            v["cy"],
            **own,
            roll=v["roll"],
            pitch=v["pitch"],
        )

    def pack(
        self,
        roll: float,
        pitch: float,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        **own: float,
    ) -> F64:
        """The parameter vector of camera values (fixed values are ignored).

        Own parameters not given start at their declared default.
        """
        theta = [roll, pitch, math.log(fx)]
        if self.separate_focals:
            theta.append(math.log(fy))
        else:
            theta[2] = 0.5 * (math.log(fx) + math.log(fy))
        if self.estimate_cx:
            theta.append(cx)
        if self.estimate_cy:
            theta.append(cy)
        theta += [float(own.get(n, self.parameter(n).default)) for n in self.own]
        return np.array(theta, dtype=np.float64)

    def pack_camera(self, camera: IntrinsicCamera) -> F64:
        """The parameter vector of a camera (own parameters it lacks at their defaults)."""
        own = {n: float(getattr(camera, n)) for n in self.own if hasattr(camera, n)}
        return self.pack(
            camera.roll, camera.pitch, camera.fx, camera.fy, camera.cx, camera.cy, **own
        )


def normalise_angles(roll: float, pitch: float) -> tuple[float, float]:
    """Map any ``(roll, pitch)`` to the same world-up with pitch in ``[−π/2, π/2]``.

    ``a(r, p)`` is ``2π``-periodic in both and ``a(r + π, π − p) = a(r, p)``; roll is
    returned in ``(−π, π]``.
    """
    p = math.remainder(pitch, 2 * math.pi)  # (−π, π]
    r = roll
    if p > math.pi / 2:
        p, r = math.pi - p, r + math.pi
    elif p < -math.pi / 2:
        p, r = -math.pi - p, r + math.pi
    r = math.remainder(r, 2 * math.pi)
    if r == -math.pi:
        r = math.pi
    return r, p


def signed_angle(observed: F64, predicted: F64) -> F64:
    """Signed angle from observed to predicted 2-vectors ``(N, 2)``, in ``(−π, π]``."""
    cross = observed[:, 0] * predicted[:, 1] - observed[:, 1] * predicted[:, 0]
    dot = observed[:, 0] * predicted[:, 0] + observed[:, 1] * predicted[:, 1]
    out: F64 = np.arctan2(cross, dot)
    return out


def masked_residuals(
    samples: Samples, ux: F64, uy: F64, n: F64, c: F64, valid: NDArray[np.bool_]
) -> F64:
    """Weighted residuals from a predicted up ``(ux, uy)`` and latitude ``atan2(n, c)``.

    Pixels the camera cannot see get ``INVISIBLE_RESIDUAL``.
    """
    obs = samples.up
    with np.errstate(invalid="ignore"):
        e_up = np.where(
            valid,
            np.arctan2(obs[:, 0] * uy - obs[:, 1] * ux, obs[:, 0] * ux + obs[:, 1] * uy),
            INVISIBLE_RESIDUAL,
        )
        e_lat = np.where(valid, np.arctan2(n, c) - samples.latitude, INVISIBLE_RESIDUAL)
    out: F64 = np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])
    return out


def generic_residuals(problem: Problem, samples: Samples, theta: F64) -> F64:
    """Residuals ``(2N,)`` of any model from its own fields; unseen pixels get a constant.

    A parameter vector outside the model's domain sees no pixel.
    """
    try:
        camera = problem.camera(theta)
    except PFieldsError:
        return np.concatenate([samples.sqrt_up, samples.sqrt_latitude]) * INVISIBLE_RESIDUAL
    field = perspective_at(camera, samples.xy)
    valid = field.valid
    up: F64 = field.up.astype(np.float64, copy=False)
    with np.errstate(invalid="ignore"):
        e_up = np.where(valid, signed_angle(samples.up, up), INVISIBLE_RESIDUAL)
        e_lat = np.where(valid, field.latitude - samples.latitude, INVISIBLE_RESIDUAL)
    out: F64 = np.concatenate([samples.sqrt_up * e_up, samples.sqrt_latitude * e_lat])
    return out


def robust_cost(values: F64, loss: str, scale: float) -> float:
    """``0.5 · C² · Σ ρ((r/C)²)``, scipy's cost for its named losses."""
    z = (values / scale) ** 2
    if loss == "linear":
        rho = z
    elif loss == "huber":
        rho = np.where(z <= 1, z, 2 * np.sqrt(z) - 1)
    elif loss == "soft_l1":
        rho = 2 * (np.sqrt(1 + z) - 1)
    elif loss == "cauchy":
        rho = np.log1p(z)
    else:  # arctan
        rho = np.arctan(z)
    return float(0.5 * scale * scale * np.sum(rho))
