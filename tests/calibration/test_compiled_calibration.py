"""The calibration's compiled kernels (numba: ``pfields._compiled``) against the NumPy routes.

``pinhole_rows`` against ``pinhole._block`` (residuals to 1e-14 rad, every Jacobian column
to 1e-12 of its largest entry: the kernels' ``atan2`` is a polynomial within a few 1e-16
rad of NumPy's), ``robust_rows`` against the blocked NumPy route of ``robust_normal``
(every loss, with and without the Jacobian, outliers and a NaN residual), a noisy
every-pixel ``calibrate`` with the kernels against ``PFIELDS_COMPILED=0`` (the same camera
to 1e-9 of its standard errors, the same evaluations); then the fallbacks: no numba, a
kernel that fails to compile, a non-contiguous Jacobian, problems below ``MIN_SAMPLES``.
"""

from __future__ import annotations

import logging
import math
import sys

import numpy as np
import pytest

import pfields as pf
import pfields.calibration as calibration_package
from pfields import _compiled as compiled
from pfields.calibration import calibrate, perturb_field, solver, uncertainty
from pfields.calibration import pinhole as pinhole_module
from pfields.calibration.problem import Problem
from pfields.calibration.samples import make_samples

LOSSES = ("linear", "huber", "soft_l1", "cauchy", "arctan")
#: The kernels' residuals equal the NumPy route's to this (rad).
RESIDUAL_ATOL = 1e-14
#: Each Jacobian column and each entry of the normal equations to this relative to its
#: largest entry.
RELATIVE = 1e-12


@pytest.fixture
def kernels(monkeypatch: pytest.MonkeyPatch):
    """The kernels' module (numba installed) for problems of any size, no failure recorded."""
    pytest.importorskip("numba")
    module = solver.KERNELS.module()
    assert module is not None
    monkeypatch.setattr(solver, "MIN_SAMPLES", 1)
    yield module
    assert not compiled._failed, compiled._failed


numpy_route = compiled.numpy_routes


def field_samples(cam: pf.Pinhole, sigma_px: float = 3.0):
    return make_samples(
        perturb_field(pf.perspective_field(cam), 0, sigma_px=sigma_px), None, None, None, 0.5
    )


CASES = [
    # separate focals, estimate cx, estimate cy, pitch (deg): the zenith in view at 80°
    (False, True, True, -20.0),
    (True, True, True, 35.0),
    (True, False, True, 80.0),
    (False, False, False, -80.0),
    (False, True, False, 5.0),
]


@pytest.mark.parametrize(("separate", "cx", "cy", "pitch"), CASES)
def test_pinhole_rows_are_the_numpy_route(kernels, separate, cx, cy, pitch) -> None:
    w, h = 61, 47
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=75, roll_deg=-30, pitch_deg=pitch, cx=27, cy=25)
    samples = field_samples(cam, sigma_px=6.0)  # noisy: some up residuals beyond 90°
    problem = Problem(pf.Pinhole, w, h, separate, cx, cy, w / 2, h / 2)
    theta = problem.pack_camera(cam.replace(fy=cam.fx * 1.3)) + 0.02
    got = pinhole_module.pinhole_residuals(problem, samples, theta, jacobian=True)
    alone = pinhole_module.pinhole_residuals(problem, samples, theta)[0]
    with numpy_route():
        want = pinhole_module.pinhole_residuals(problem, samples, theta, jacobian=True)
    assert got[1] is not None
    assert want[1] is not None
    assert np.any(np.abs(want[0][: samples.count]) > math.pi / 2 * samples.sqrt_up)
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=RESIDUAL_ATOL)
    np.testing.assert_array_equal(alone, got[0])
    scale = np.abs(want[1]).max(axis=0)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=RELATIVE * scale.max())
    for k in range(problem.size):
        assert np.abs(got[1][:, k] - want[1][:, k]).max() <= RELATIVE * scale[k]


def test_pinhole_rows_keep_atan2s_zenith_and_quadrants(kernels) -> None:
    """A sample at the image of the zenith (``‖q × a‖ = 0``) and up vectors turned by
    more than 90°: the kernel's angles are C's ``atan2`` there."""
    w, h = 41, 41
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=90, pitch_deg=90, cx=20, cy=20)
    samples = field_samples(cam, sigma_px=0.0)
    samples.up[::3] *= -1.0  # turned by 180°
    for name in ("up_x", "up_y"):
        samples.__dict__.pop(name, None)
    problem = Problem(pf.Pinhole, w, h, False, True, True, w / 2, h / 2)
    theta = problem.pack_camera(cam)
    got = pinhole_module.pinhole_residuals(problem, samples, theta, jacobian=True)
    with numpy_route():
        want = pinhole_module.pinhole_residuals(problem, samples, theta, jacobian=True)
    np.testing.assert_array_equal(np.isnan(got[0]), np.isnan(want[0]))
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=RESIDUAL_ATOL)
    assert got[1] is not None
    assert want[1] is not None
    finite = np.isfinite(want[1])
    np.testing.assert_array_equal(np.isfinite(got[1]), finite)
    np.testing.assert_allclose(got[1][finite], want[1][finite], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("loss", LOSSES)
@pytest.mark.parametrize("with_jacobian", [False, True])
def test_robust_rows_are_the_numpy_route(kernels, loss, with_jacobian) -> None:
    rng = np.random.default_rng(7)
    m, p = 5000, 5
    r = rng.normal(0, 0.08, m)
    r[::97] = 3.0  # outliers: curvature weights clipped at 0
    jac = np.ascontiguousarray(rng.normal(size=(p, m))).T if with_jacobian else None
    got = solver.robust_normal(r, jac, loss, 0.05)
    with numpy_route():
        want = solver.robust_normal(r, jac, loss, 0.05)
    assert got[0] == pytest.approx(want[0], rel=1e-13)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-14)
    np.testing.assert_allclose(got[2], want[2], rtol=1e-14, atol=1e-15)
    if jac is None:
        assert got[3] is None
        assert want[3] is None
        return
    assert got[3] is not None
    assert want[3] is not None
    for a, b in zip(got[3], want[3], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=RELATIVE * np.abs(b).max(initial=1.0))
    hessian = got[3][0]
    np.testing.assert_array_equal(hessian, hessian.T)


@pytest.mark.parametrize("with_jacobian", [False, True])
def test_robust_rows_do_not_depend_on_the_threads(kernels, with_jacobian) -> None:
    """Chunks of ``solver._CHUNK`` residuals (the last one partial) over one, two or three
    threads: the same bits (each chunk's sums in its own slot, added in order), and the
    NumPy route's numbers to rounding."""
    rng = np.random.default_rng(5)
    m, p = 2 * solver._CHUNK + 1234, 5
    r = rng.standard_t(3, m) * 0.03
    jac = np.ascontiguousarray(rng.normal(size=(p, m))).T if with_jacobian else None
    results = []
    try:
        for count in (1, 2, 3):
            compiled.set_num_threads(count)
            results.append(solver.robust_normal(r, jac, "cauchy", 0.05))
    finally:
        compiled.set_num_threads(None)
    with numpy_route():
        want = solver.robust_normal(r, jac, "cauchy", 0.05)
    for got in results:
        assert got[0] == results[0][0]
        np.testing.assert_array_equal(got[1], results[0][1])
        np.testing.assert_array_equal(got[2], results[0][2])
        assert got[0] == pytest.approx(want[0], rel=1e-13)
        if jac is None:
            assert got[3] is None
            continue
        assert got[3] is not None
        assert want[3] is not None
        for a, b, first in zip(got[3], want[3], results[0][3], strict=True):  # type: ignore[arg-type]
            np.testing.assert_array_equal(a, first)
            np.testing.assert_allclose(a, b, rtol=0, atol=RELATIVE * np.abs(b).max())


@pytest.mark.parametrize("loss", LOSSES)
def test_robust_rows_keep_nan(kernels, loss) -> None:
    """A NaN residual (a trial the camera overflows at) stays NaN where NumPy's does."""
    r = np.array([0.01, np.nan, 0.2, -0.5, 0.3])
    jac = np.ascontiguousarray(np.ones((2, 5))).T
    got = solver.robust_normal(r, jac, loss, 0.05)
    with numpy_route():
        want = solver.robust_normal(r, jac, loss, 0.05)
    assert math.isnan(got[0])
    assert math.isnan(want[0])
    for a, b in zip((*got[1:3], *got[3]), (*want[1:3], *want[3]), strict=True):  # type: ignore[misc]
        np.testing.assert_allclose(a, b, rtol=1e-13, equal_nan=True)


@pytest.mark.parametrize("spread", [1e-7, 1e-3, 0.02, 0.3])
def test_the_cauchy_cost_of_products_is_the_sum_of_log1p(kernels, spread) -> None:
    """Blocks whose mean ``min(z, 1)`` reaches ``PRODUCT_MEAN`` (noisy fits) take the
    logarithms of products of ``1 + z``: within 3.1e-14 of Σ log1p z (the kernel module's
    bound); near-exact fits (``z`` ~ 1e-12) and groups whose product overflows take log1p."""
    rng = np.random.default_rng(11)
    r = rng.standard_t(3, 10_000) * spread
    r[5000:5008] = 1e100  # a group whose product overflows
    r[7000] = 4e-153  # z underflows to 0 in a product group
    d1, curvature = np.empty(r.size), np.empty(r.size)
    both, total = np.zeros((1, 0, 1)), np.zeros(1)  # one chunk of every residual
    chunk = r.size
    args = (r, np.zeros((0, r.size)), 3, 0.05, chunk, d1, curvature, both, total)
    kernels.robust_rows(0, 1, *args)
    z = (r / 0.05) ** 2
    want = np.log1p(z)
    assert total[0] == pytest.approx(float(want.sum()), rel=3.1e-14, abs=0.0)
    if spread < 1e-2:  # every block below PRODUCT_MEAN but the overflowing one's: log1p
        assert np.mean(np.minimum(z[:2048], 1.0)) < kernels.PRODUCT_MEAN


@pytest.mark.parametrize(("height", "width", "block"), [(61, 47, 3), (40, 40, 5), (33, 70, 4)])
def test_cell_rows_are_the_numpy_route(kernels, height, width, block) -> None:
    """The covariance's cells of ``J`` and ``√ψ' J`` over every grid point (the last cells
    of a row or column partial): the block sums of the NumPy route to rounding, and the
    same bits on one, two or three threads."""
    cam = pf.Pinhole.from_degrees(width, height, vfov_deg=70, roll_deg=5)
    samples = make_samples(pf.perspective_field(cam), None, None, None, 0.5)
    assert uncertainty._every_point(samples)
    rng = np.random.default_rng(2)
    m = 2 * samples.count
    jacobian = np.ascontiguousarray(rng.normal(size=(6, m))).T
    weights = rng.uniform(0.0, 1.0, m)
    hessian = np.eye(6)
    index = (None, uncertainty._cell_shape(samples, block))
    got = []
    try:
        for count in (1, 2, 3):
            compiled.set_num_threads(count)
            cells = uncertainty._jacobian_cells(samples, jacobian, weights, block, index, hessian)
            got.append(cells)
    finally:
        compiled.set_num_threads(None)
    with numpy_route():
        want = uncertainty._jacobian_cells(samples, jacobian, weights, block, index, hessian)
    for cells in got:
        for a, b, first in zip(cells, want, got[0], strict=True):
            np.testing.assert_array_equal(a, first)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * np.abs(b).max())
    plain = uncertainty._cells(samples, jacobian.T, block)[0]
    np.testing.assert_allclose(got[0][0], plain, rtol=0, atol=1e-13 * np.abs(plain).max())
    scaled = uncertainty._cells(samples, jacobian.T * np.sqrt(weights), block)[0]
    np.testing.assert_allclose(got[0][1], scaled, rtol=0, atol=1e-13 * np.abs(scaled).max())


def test_the_covariance_with_the_kernels_is_the_numpy_routes(kernels) -> None:
    """``correlated_score`` of an every-pixel fit (cells of 3 × 3 grid points): the same
    correlation and ``B`` to rounding with the kernels' cells and the fit's ``JᵀWJ``."""
    cam = pf.Pinhole.from_degrees(150, 130, vfov_deg=70, roll_deg=5, pitch_deg=-15)
    samples = field_samples(cam)
    rng = np.random.default_rng(4)
    m = 2 * samples.count
    influence = 0.02 * rng.standard_normal(m)
    jacobian = np.ascontiguousarray(rng.normal(size=(5, m))).T
    weights = rng.uniform(0.2, 1.0, m)
    jw = jacobian * np.sqrt(weights)[:, None]
    hessian = jw.T @ jw
    got = uncertainty.correlated_score(samples, influence, jacobian, weights, hessian)
    with numpy_route():
        want = uncertainty.correlated_score(samples, influence, jacobian, weights)
    assert got[0].block == want[0].block == 3
    np.testing.assert_allclose(got[0].kernel, want[0].kernel, rtol=1e-10, atol=1e-22)
    np.testing.assert_allclose(got[1], want[1], rtol=1e-10)


def noisy_field(size: int = 160) -> pf.PerspectiveField:
    cam = pf.Pinhole.from_degrees(
        size, size, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=0.45 * size, cy=0.55 * size
    )
    return perturb_field(pf.perspective_field(cam), 0, sigma_px=size / 40)


def test_an_every_pixel_calibrate_is_the_numpy_routes(kernels) -> None:
    field = noisy_field()
    got = calibrate(field, max_pixels=None)
    with numpy_route():
        want = calibrate(field, max_pixels=None)
    assert got.success
    assert want.success
    assert (got.nfev, got.iterations) == (want.nfev, want.iterations)
    for name in ("roll", "pitch", "cx", "cy"):
        difference = abs(getattr(got.camera, name) - getattr(want.camera, name))
        assert difference <= 1e-9 * want.stderr[name], name
    assert abs(got.camera.fx - want.camera.fx) <= 1e-9 * want.stderr["focal"]
    np.testing.assert_allclose(got.covariance, want.covariance, rtol=1e-9)
    assert got.warnings == want.warnings


def test_the_default_grid_and_small_problems_take_the_numpy_route(monkeypatch) -> None:
    """Below ``MIN_SAMPLES`` (the default grid of 4 096 pixels always): no kernel runs."""
    calls: list[str] = []
    for method in ("run", "run_rows"):
        original = getattr(solver.KERNELS, method)

        def logged(name, *a, original=original):
            calls.append(name)
            return original(name, *a)

        monkeypatch.setattr(solver.KERNELS, method, logged)
    calibrate(noisy_field(320))
    assert not calls
    assert solver.MIN_SAMPLES > 4096


def test_a_non_contiguous_jacobian_takes_the_numpy_route(kernels, monkeypatch) -> None:
    calls: list[str] = []
    original = kernels.robust_rows
    monkeypatch.setattr(kernels, "robust_rows", lambda *a: calls.append("k") or original(*a))
    rng = np.random.default_rng(1)
    r = rng.normal(0, 0.08, 3000)
    jac = rng.normal(size=(3000, 4))  # C order: its transpose is not contiguous
    got = solver.robust_normal(r, jac, "cauchy", 0.05)
    assert not calls
    with numpy_route():
        want = solver.robust_normal(r, jac, "cauchy", 0.05)
    assert got[3] is not None
    assert want[3] is not None
    for a, b in zip(got[3], want[3], strict=True):
        np.testing.assert_array_equal(a, b)  # the NumPy route's own bits
    solver.robust_normal(r, np.asfortranarray(jac), "cauchy", 0.05)
    assert calls == ["k"]


@pytest.fixture
def no_numba(monkeypatch):
    """numba (and so the kernels' module) cannot be imported, as when it is not installed."""
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setitem(sys.modules, "pfields.calibration._compiled_kernels", None)
    monkeypatch.delattr(calibration_package, "_compiled_kernels", raising=False)
    monkeypatch.setattr(solver, "MIN_SAMPLES", 1)
    compiled._load.cache_clear()
    yield
    compiled._load.cache_clear()


def test_without_numba_the_numpy_route_runs(no_numba, caplog) -> None:
    field = noisy_field(64)
    with numpy_route():
        want = calibrate(field, max_pixels=None)
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        assert solver.KERNELS.module() is None
        got = calibrate(field, max_pixels=None)
    assert got.camera == want.camera
    np.testing.assert_array_equal(got.covariance, want.covariance)


def test_a_kernel_that_fails_falls_back_once(kernels, monkeypatch, caplog) -> None:
    monkeypatch.setattr(compiled, "_failed", [])

    def broken(*arguments: object) -> None:  # as numba's typing or lowering errors do
        raise RuntimeError("a kernel that does not compile")

    monkeypatch.setattr(kernels, "pinhole_rows", broken)
    field = noisy_field(64)
    with numpy_route():
        want = calibrate(field, max_pixels=None)
    with caplog.at_level(logging.DEBUG, logger=compiled.__name__):
        got = [calibrate(field, max_pixels=None) for _ in range(2)]
    for result in got:
        assert result.camera == want.camera
        np.testing.assert_array_equal(result.covariance, want.covariance)
    assert len(compiled._failed) == 1
    assert solver.KERNELS.module() is None  # not tried again in this process
    monkeypatch.setattr(compiled, "_failed", [])
