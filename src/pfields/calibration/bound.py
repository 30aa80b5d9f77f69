"""The Cramér–Rao bound of a calibration under independent noise: what no estimator beats.

With independent Gaussian noise of standard deviation ``σ`` (radians) on every pixel's up
angle and latitude, the residuals of [`calibrate`][pfields.calibrate] at the true camera are
that noise (at ``up_weight = 0.5`` and unit weights each residual is an angle error), so
the covariance of any unbiased estimate of the parameters ``θ`` is at least

    C = (JᵀJ / σ² + Λ)⁻¹

with ``J`` the ``2N × P`` Jacobian of the residuals at the true ``θ`` and ``Λ`` the
information of the Gaussian priors the fit uses (the model's declared ones,
``Parameter.prior``; ``1/sigma²`` on the parameter's diagonal). The benchmark
``benchmarks/calibration_bound.py`` and ``tests/calibration/test_bound.py`` compare the
errors of ``calibrate`` and its reported standard errors with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..cameras import IntrinsicCamera
from ..errors import InvalidInputError, InvalidTypeError
from ..fields import perspective_field
from .problem import F64

__all__ = ["information_bound"]


def information_bound(
    camera: IntrinsicCamera,
    noise: float,
    *,
    estimate: Sequence[str] | None = None,
    estimate_principal_point: bool = True,
    max_pixels: int | None = None,
) -> tuple[tuple[str, ...], F64]:
    """The Cramér–Rao covariance of ``calibrate(perspective_field(camera), camera.model, ...)``.

    Parameters
    ----------
    camera : IntrinsicCamera
        The true camera (a plain one, of a calibratable model).
    noise : float
        ``σ``: the standard deviation in radians of the independent noise on every
        pixel's up angle and latitude, ``> 0``.
    estimate, estimate_principal_point, max_pixels
        As in [`calibrate`][pfields.calibrate] (default: the model's default estimate set,
        every pixel).

    Returns
    -------
    names : tuple of str
        The parameters, as ``CalibrationResult.parameter_names``.
    covariance : ndarray, shape (P, P)
        ``(JᵀJ/σ² + Λ)⁻¹`` in their units (radians, log pixels, pixels, own units).

    Raises
    ------
    InvalidTypeError
        ``camera`` is not an ``IntrinsicCamera``.
    InvalidInputError
        ``noise`` not finite and ``> 0``; the field does not determine the parameters (a
        singular information matrix).
    """
    from .prepare import prepare

    if not isinstance(camera, IntrinsicCamera):
        raise InvalidTypeError(f"camera must be an IntrinsicCamera; got {type(camera).__name__}")
    if not (isinstance(noise, (int, float)) and math.isfinite(noise) and noise > 0):
        raise InvalidInputError(f"noise must be a finite number of radians > 0; got {noise!r}")
    setup = prepare(
        perspective_field(camera),
        camera.model,
        estimate=estimate,
        estimate_principal_point=estimate_principal_point,
        separate_focals=False,
        weights=None,
        mask=None,
        loss="linear",
        loss_scale=1.0,
        initial=camera,
        max_pixels=max_pixels,
        up_weight=0.5,
        max_iterations=1,
        priors=None,
    )
    problem = setup.problem
    theta = problem.pack_camera(camera)
    jacobian = setup.plugin.residuals(problem, setup.samples, theta, jacobian=True)[1]
    assert jacobian is not None
    information = jacobian.T @ jacobian / noise**2
    index = {n: i for i, n in enumerate(problem.names)}
    for term in setup.fit.priors:  # the model's declared priors, on its own parameters
        information[index[term.name], index[term.name]] += 1.0 / term.sigma**2
    try:
        covariance: F64 = np.linalg.inv(information)
    except np.linalg.LinAlgError as error:
        raise InvalidInputError(
            f"the field of this {camera.model} camera does not determine {problem.names}"
        ) from error
    return problem.names, 0.5 * (covariance + covariance.T)
