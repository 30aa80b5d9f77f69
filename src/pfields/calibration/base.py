"""How [`calibrate`][pfields.calibrate] fits one camera model: the plugin interface.

A [`ModelCalibration`][pfields.calibration.base.ModelCalibration] proposes starting points
([`candidates`][pfields.calibration.base.ModelCalibration.candidates])
and computes residuals with their Jacobian
([`residuals`][pfields.calibration.base.ModelCalibration.residuals]). The
base class works for every model with focal lengths and a principal point, from the
camera's own kernels and the implicit derivative of its unprojection
([`implicit_residuals`][pfields.calibration.base.implicit_residuals]); a model's plugin
module (here: ``pinhole``, ``unified``, ``equirectangular``) overrides what it can do in
closed form.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from ..cameras import IntrinsicCamera, centered_vfov
from ..errors import PFieldsError
from .edge_rays import implicit_vfov_gradient
from .implicit import implicit_residuals
from .problem import F64, Problem, Samples

__all__ = [
    "FINITE_DIFFERENCE_STEP",
    "ModelCalibration",
    "finite_difference_jacobian",
    "implicit_residuals",
]

#: Relative step of the central differences of the generic Jacobian.
FINITE_DIFFERENCE_STEP = 1e-6


def finite_difference_jacobian(
    fun: Callable[[F64], F64], theta: F64, low: F64, high: F64, value: F64 | None = None
) -> F64:
    """Central-difference Jacobian ``(M, P)`` of ``fun`` at ``theta``, inside the bounds.

    The step of parameter ``i`` is ``FINITE_DIFFERENCE_STEP · max(1, |θ_i|)``. In the
    interior the difference is central; at a bound it is the one-sided second-order
    difference ``(−3 f(θ) + 4 f(θ ± h) − f(θ ± 2h)) / (±2h)``. Both err by ``O(h²)``
    (about 1e-10 relative for smooth residuals).
    """
    f0 = fun(theta) if value is None else value
    jac = np.empty((f0.shape[0], theta.shape[0]))

    def at(i: int, step: float) -> F64:
        moved = theta.copy()
        moved[i] += step
        return fun(moved)

    for i in range(theta.shape[0]):
        h = FINITE_DIFFERENCE_STEP * max(1.0, abs(float(theta[i])))
        if float(theta[i]) + 2 * h > high[i]:
            jac[:, i] = (3 * f0 - 4 * at(i, -h) + at(i, -2 * h)) / (2 * h)
        elif float(theta[i]) - h < low[i]:
            jac[:, i] = (-3 * f0 + 4 * at(i, h) - at(i, 2 * h)) / (2 * h)
        else:
            jac[:, i] = (at(i, h) - at(i, -h)) / (2 * h)
    return jac


class ModelCalibration:
    """The calibration of one camera model; this base class is the generic route.

    Attributes
    ----------
    model : type of IntrinsicCamera or None
        The model the plugin is for (None: any model).
    analytic : bool
        True when [`residuals`][pfields.calibration.base.ModelCalibration.residuals] returns an
        analytic Jacobian (a closed form of the model; the solver then evaluates it with
        every trial). The generic route's is implicit (``implicit_residuals``): about two
        and a half residual evaluations' worth, evaluated at accepted points only.
    solves : int
        From how many of its best-scoring candidates the local solver runs (the lowest
        cost wins; the search ends at the first exact fit). The generic route's starts are
        not closed-form and the cost of a start does not tell its basin: 3. The analytic
        plugins' starts are: 1.
    """

    model: ClassVar[type[IntrinsicCamera] | None] = None
    analytic: ClassVar[bool] = False
    solves: ClassVar[int] = 3

    @property
    def coarse_to_fine(self) -> bool:
        """Whether the starts are first solved on a thinning of the grid (``prepare``).

        On at most ``prepare.START_PIXELS`` pixels, under a soft loss (``_race``), before
        the full grid: a start many degrees off then costs evaluations of a few hundred
        pixels, and the full grid's solve starts next to its minimum. Default: when the
        residuals are not analytic (the generic route). The unified and equirectangular
        plugins say True (their starts are not exact for their models: 19–20 full-grid
        evaluations from them under the Cauchy loss); the pinhole's closed-form start is
        exact on a clean field, so it solves on the full grid at once.
        """
        return not self.analytic

    def residuals(
        self, problem: Problem, samples: Samples, theta: F64, *, jacobian: bool = False
    ) -> tuple[F64, F64 | None]:
        """Residuals ``(2N,)`` at ``θ`` and, on request, their Jacobian ``(2N, P)``.

        Generic: the camera's own field at the samples and its derivative through the
        implicit function theorem
        ([`implicit_residuals`][pfields.calibration.base.implicit_residuals]).
        """
        return implicit_residuals(problem, samples, theta, jacobian=jacobian)

    def start_residuals(self, problem: Problem, samples: Samples, theta: F64) -> F64:
        """Residuals ``(2N,)`` that rank a start (``prepare.best_starts``).

        Generic: ``implicit_residuals(..., score=True)`` (a distortion model skips its
        domain search where Newton's method from the undistorted guess converges); a
        plugin with residuals of its own ranks by them.
        """
        if type(self).residuals is not ModelCalibration.residuals:
            return self.residuals(problem, samples, theta)[0]
        return implicit_residuals(problem, samples, theta, score=True)[0]

    def trial_residuals(self, problem: Problem, samples: Samples, theta: F64) -> F64:
        """Residuals ``(2N,)`` of a solver's trial step: each ``|r_i|`` at least the exact one.

        The solver only compares a trial's cost with the current one's and evaluates an
        accepted trial again with its Jacobian, so a bound that is exact wherever it is cheap
        to be decides as the exact residuals do. Generic:
        ``implicit_residuals(..., trial=True)`` (a distortion model's samples whose warm
        unprojection does not converge count as unseen, instead of the model's own
        unprojection of every sample); a plugin with residuals of its own: those.
        """
        if type(self).residuals is not ModelCalibration.residuals:
            return self.residuals(problem, samples, theta)[0]
        return implicit_residuals(problem, samples, theta, trial=True)[0]

    def candidates(self, problem: Problem, samples: Samples, loss: str, scale: float) -> list[F64]:
        """Starting points ``θ`` (any order; the caller keeps the one of lowest cost)."""
        from .generic import generic_candidates

        return generic_candidates(problem, samples, loss, scale)

    def vfov_gradient(self, problem: Problem, theta: F64) -> F64:
        """``∂ vfov / ∂θ`` of the centred vfov (``pfields.centered_vfov``), for its stderr.

        Generic: implicit differentiation of the unprojection of its two rays
        ([`implicit_vfov_gradient`][pfields.calibration.edge_rays.implicit_vfov_gradient]);
        where that does not apply, differences of the camera's centred vfov in the
        focal(s) and the own parameters, central inside the bounds and one-sided at them
        (``finite_difference_jacobian``). Roll, pitch and the principal point do not move
        it (its rays are taken about the principal point). NaN when a step leaves the
        cameras' domain all the same (a principal point at its limit).
        """
        implicit = implicit_vfov_gradient(problem, theta)
        if implicit is not None:
            return implicit
        low, high = problem.bounds()
        moving = np.array(
            [n.startswith("log_") or k >= problem.own_start for k, n in enumerate(problem.names)]
        )

        def vfov(t: F64) -> F64:
            full = theta.copy()
            full[moving] = t
            return np.array([centered_vfov(problem.camera(full))])

        grad = np.zeros(problem.size)
        try:
            grad[moving] = finite_difference_jacobian(
                vfov, theta[moving], low[moving], high[moving]
            )[0]
        except PFieldsError:
            return np.full(problem.size, np.nan)
        return grad

    def __repr__(self) -> str:
        name = "any model" if self.model is None else self.model.model
        return f"{type(self).__name__}({name})"


def focal_index(problem: Problem) -> int:
    """Index in ``θ`` of ``log fy`` (or of the one ``log focal``)."""
    return 3 if problem.separate_focals else 2


def log_focal_shift(theta: F64, problem: Problem, shift: float) -> None:
    """Add ``shift`` to the log focal(s) of ``θ`` in place."""
    theta[2 : 4 if problem.separate_focals else 3] += shift


def is_finite(values: F64) -> bool:
    """Every entry finite."""
    return bool(np.isfinite(values).all()) and not math.isnan(float(values.sum()))
