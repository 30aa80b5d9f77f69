"""The joint least-squares problem of several images with shared parameters.

The parameters of [`calibrate_many`][pfields.calibrate_many] are laid out as
``z = (shared, local of image 0, local of image 1, …)`` (``Layout``). The normal equations
have a block-arrow structure — a dense block for the shared parameters, one small block per
image and the couplings between them (``BlockSystem``) — so a damped step is solved through
the Schur complement of the per-image blocks, in time linear in the number of images; the
same blocks give each image's marginal covariance (``joint_covariance``, the sandwich with
each image's own residual correlation) and what the joint fit knows of each image's
parameters (``frame_hessians``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from .fit import ImageFit, ImagePoint
from .priors import PriorTerm, prior_values
from .problem import F64
from .uncertainty import correlated_score

__all__ = [
    "BlockSystem",
    "Joint",
    "JointPoint",
    "Layout",
    "diagonal_matrices",
    "frame_hessians",
    "joint_bounds",
    "joint_covariance",
]


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where each image's parameters live in the joint vector ``z``.

    ``z = (shared, local of image 0, local of image 1, …)``; ``shared_index`` and
    ``local_index`` are positions in one image's ``θ``.
    """

    shared_index: NDArray[np.intp]
    local_index: NDArray[np.intp]
    count: int

    @property
    def shared(self) -> int:
        """``S``: the shared parameters' count."""
        return int(self.shared_index.size)

    @property
    def local(self) -> int:
        """``L``: each image's own parameters' count."""
        return int(self.local_index.size)

    @property
    def size(self) -> int:
        """The length of ``z``."""
        return self.shared + self.count * self.local

    def theta(self, z: F64, i: int) -> F64:
        """Image ``i``'s parameter vector."""
        out = np.empty(self.shared + self.local)
        out[self.shared_index] = z[: self.shared]
        start = self.shared + i * self.local
        out[self.local_index] = z[start : start + self.local]
        return out

    def pack(self, thetas: list[F64]) -> F64:
        """``z`` from the images' vectors (the shared part: their median)."""
        shared = np.median(np.stack([t[self.shared_index] for t in thetas]), axis=0)
        return np.concatenate([shared, *[t[self.local_index] for t in thetas]])


@dataclasses.dataclass(frozen=True)
class BlockSystem:
    """The block-arrow normal system ``H δ = −g`` of the joint problem.

    ``hss (S, S)``, ``hsl (n, S, L)``, ``hll (n, L, L)``; ``gs (S,)``, ``gl (n, L)``.
    """

    hss: F64
    hsl: F64
    hll: F64
    gs: F64
    gl: F64

    def gradient(self) -> F64:
        """``g`` in the order of ``z``."""
        return np.concatenate([self.gs, self.gl.reshape(-1)])

    def diagonal(self) -> F64:
        """``diag H``."""
        return np.concatenate(
            [np.diagonal(self.hss), np.diagonal(self.hll, axis1=1, axis2=2).reshape(-1)]
        )

    def solve(self, mu: float, free: NDArray[np.bool_]) -> F64 | None:
        """The damped step by the Schur complement of the per-image blocks."""
        s = self.hss.shape[0]
        n, ell = self.gl.shape
        fs = free[:s]
        fl = free[s:].reshape(n, ell)
        scale = max(1.0, float(np.max(np.abs(self.hss), initial=0.0)))
        hss = self.hss + mu * np.diag(np.maximum(np.diagonal(self.hss), 1e-30 * scale))
        dl = np.diagonal(self.hll, axis1=1, axis2=2)
        hll = self.hll + mu * diagonal_matrices(np.maximum(dl, 1e-30 * scale))
        hsl, gs, gl = self.hsl.copy(), -self.gs.copy(), -self.gl.copy()
        # frozen parameters: their rows and columns become the identity, their step 0
        hss[~fs, :] = 0.0
        hss[:, ~fs] = 0.0
        hss[~fs, ~fs] = 1.0
        gs[~fs] = 0.0
        hsl[:, ~fs, :] = 0.0
        hsl = hsl * fl[:, None, :]
        hll = hll * (fl[:, :, None] & fl[:, None, :])
        hll = hll + diagonal_matrices((~fl).astype(np.float64))
        gl = gl * fl
        try:
            inv = np.linalg.inv(hll)  # (n, L, L)
            k = hsl @ inv  # (n, S, L)
            schur = hss - np.einsum("nsl,ntl->st", k, hsl)
            rhs = gs - np.einsum("nsl,nl->s", k, gl)
            ds = np.linalg.solve(schur, rhs)
            dl_step = np.einsum("nlm,nm->nl", inv, gl - np.einsum("nsl,s->nl", hsl, ds))
        except np.linalg.LinAlgError:
            return None
        step = np.concatenate([ds, dl_step.reshape(-1)])
        return step if bool(np.isfinite(step).all()) else None

    def curvature(self, step: F64) -> float:
        """``δᵀ H δ``."""
        s = self.hss.shape[0]
        n, ell = self.gl.shape
        ds, dl = step[:s], step[s:].reshape(n, ell)
        cross = float(np.einsum("s,nsl,nl->", ds, self.hsl, dl))
        local = float(np.einsum("nl,nlm,nm->", dl, self.hll, dl))
        return float(ds @ self.hss @ ds) + 2.0 * cross + local


def diagonal_matrices(values: F64) -> F64:
    """``(n, L)`` → ``(n, L, L)`` diagonal matrices."""
    out = np.zeros((*values.shape, values.shape[-1]))
    idx = np.arange(values.shape[-1])
    out[..., idx, idx] = values
    return out


@dataclasses.dataclass(frozen=True)
class JointPoint:
    """The joint problem at ``z``: the images' points and the shared priors."""

    cost: float
    points: tuple[ImagePoint, ...]
    prior_residuals: F64
    prior_jacobian: F64 | None  # (K, S) over the shared parameters
    layout: Layout

    def system(self) -> BlockSystem | None:
        """The block-arrow normal system."""
        if any(p.normal is None for p in self.points) or self.prior_jacobian is None:
            return None
        lay = self.layout
        si, li = lay.shared_index, lay.local_index
        hss = np.zeros((lay.shared, lay.shared))
        gs = np.zeros(lay.shared)
        hsl, hll, gl = [], [], []
        for p in self.points:
            normal = p.normal
            assert normal is not None
            h, g = normal.hessian, normal.grad
            hss += h[np.ix_(si, si)]
            gs += g[si]
            hsl.append(h[np.ix_(si, li)])
            hll.append(h[np.ix_(li, li)])
            gl.append(g[li])
        pj = self.prior_jacobian
        hss += pj.T @ pj
        gs += pj.T @ self.prior_residuals
        return BlockSystem(
            hss,
            np.array(hsl).reshape(lay.count, lay.shared, lay.local),
            np.array(hll).reshape(lay.count, lay.local, lay.local),
            gs,
            np.array(gl).reshape(lay.count, lay.local),
        )


@dataclasses.dataclass(frozen=True)
class Joint:
    """The joint least-squares problem: one fit per image, the shared priors."""

    fits: tuple[ImageFit, ...]
    layout: Layout
    shared_priors: tuple[PriorTerm, ...] = ()
    shared_prior_weight: F64 | None = None

    def evaluate(self, z: F64, jacobian: bool) -> JointPoint:
        """The images' points and the shared priors at ``z`` (with Jacobians if asked)."""
        lay = self.layout
        points = tuple(f.evaluate(lay.theta(z, i), jacobian) for i, f in enumerate(self.fits))
        cost = float(sum(p.cost for p in points))
        p = np.zeros(0)
        pj: F64 | None = np.zeros((0, lay.shared)) if jacobian else None
        if self.shared_priors and self.shared_prior_weight is not None:
            first = self.fits[0]
            values, grads = prior_values(
                self.shared_priors, first.problem, first.plugin, lay.theta(z, 0)
            )
            p = self.shared_prior_weight * values
            cost += 0.5 * float(p @ p)
            if jacobian:
                pj = (self.shared_prior_weight[:, None] * grads)[:, lay.shared_index]
        return JointPoint(cost, points, p, pj, lay)


def joint_bounds(bounds: F64, layout: Layout) -> F64:
    """One image's bounds, laid out over ``z``."""
    return np.concatenate(
        [bounds[layout.shared_index], np.tile(bounds[layout.local_index], layout.count)]
    )


def frame_hessians(joint: Joint, point: JointPoint) -> list[F64]:
    """What the joint fit knows of each image's ``θ``: its Hessian with the others eliminated.

    Image ``i``'s block over (shared, local) with the other images' information on the
    shared parameters added, ``[[H_ss − Σ_{j≠i} K_j H_js, H_si], [H_is, H_ii]]``
    (``K_j = H_sj H_jj⁺``, a pseudo-inverse so that an image whose own parameters are not
    determined still counts), in the order of the image's ``parameter_names``: its inverse
    is the marginal of the joint inverse Hessian. ``unseparated`` and ``condition_number``
    of a frame's result read it.
    """
    lay = joint.layout
    system = point.system()
    assert system is not None
    si, li = lay.shared_index, lay.local_index
    p_size = lay.shared + lay.local
    with np.errstate(all="ignore"):
        k = system.hsl @ np.linalg.pinv(system.hll, hermitian=True)  # (n, S, L)
        taken = np.einsum("nsl,ntl->nst", k, system.hsl)  # K_j H_js
    out = []
    for i in range(lay.count):
        full = np.empty((p_size, p_size))
        full[np.ix_(si, si)] = system.hss - (taken.sum(axis=0) - taken[i])
        full[np.ix_(si, li)] = system.hsl[i]
        full[np.ix_(li, si)] = system.hsl[i].T
        full[np.ix_(li, li)] = system.hll[i]
        out.append(full)
    return out


def joint_covariance(joint: Joint, point: JointPoint) -> tuple[list[F64], bool]:
    """Each image's marginal covariance over its own ``θ`` (shared and local), by blocks.

    With ``K_i = H_si H_ii⁻¹``, ``S = H_ss − Σ K_i H_is`` (the Schur complement),
    ``V_i = [I, −K_i]`` and ``W_i = [0, H_ii⁻¹]``: ``Cov_ss = S⁻¹ (Σ V_i B_i V_iᵀ) S⁻¹``,
    ``Cov_js = −K_jᵀ Cov_ss + W_j B_j V_jᵀ S⁻¹`` and
    ``Cov_jj = K_jᵀ Cov_ss K_j − K_jᵀ S⁻¹ V_j B_j W_jᵀ − (…)ᵀ + W_j B_j W_jᵀ``.
    """
    lay = joint.layout
    system = point.system()
    assert system is not None
    s_size, ell = lay.shared, lay.local
    p_size = s_size + ell
    bad = [np.full((p_size, p_size), np.inf) for _ in range(lay.count)]
    si, li = lay.shared_index, lay.local_index
    # per-image B over (shared, local), from each image's own residual correlation
    blocks = []
    for fit, p in zip(joint.fits, point.points, strict=True):
        assert p.jacobian is not None
        _, b = correlated_score(fit.samples, p.influence, p.jacobian, p.curvature_weight)
        if fit.active_priors and p.prior_jacobian is not None:
            assert fit.prior_weight is not None
            tau = (fit.prior_weight * np.array([t.sigma for t in fit.priors])) ** 2
            b = b + p.prior_jacobian.T @ (p.prior_jacobian * tau[:, None])
        order = np.concatenate([si, li])
        blocks.append(b[np.ix_(order, order)])
    try:
        inv = np.linalg.inv(system.hll)
        k = system.hsl @ inv  # (n, S, L)
        schur = system.hss - np.einsum("nsl,ntl->st", k, system.hsl)
        values = np.linalg.eigvalsh(schur) if s_size else np.ones(1)
        local_values = np.linalg.eigvalsh(system.hll) if ell else np.ones((1, 1))
        if not (values[0] > 1e-20 * abs(values[-1]) and (local_values[:, 0] > 0).all()):
            return bad, False
        schur_inv = np.linalg.inv(schur) if s_size else np.zeros((0, 0))
    except np.linalg.LinAlgError:
        return bad, False
    q = np.zeros((s_size, s_size))
    if (
        joint.shared_priors
        and joint.shared_prior_weight is not None
        and point.prior_jacobian is not None
    ):
        tau = (joint.shared_prior_weight * np.array([t.sigma for t in joint.shared_priors])) ** 2
        q += point.prior_jacobian.T @ (point.prior_jacobian * tau[:, None])
    vs, ws = [], []
    for i, b in enumerate(blocks):
        v = np.concatenate([np.eye(s_size), -k[i]], axis=1)
        w = np.concatenate([np.zeros((ell, s_size)), inv[i]], axis=1)
        q += v @ b @ v.T
        vs.append(v)
        ws.append(w)
    cov_ss = schur_inv @ q @ schur_inv
    out = []
    for i, b in enumerate(blocks):
        kt = k[i].T
        cross = ws[i] @ b @ vs[i].T @ schur_inv  # W_j B_j V_jᵀ S⁻¹
        cov_js = -kt @ cov_ss + cross
        cov_jj = kt @ cov_ss @ k[i] - kt @ cross.T - cross @ k[i] + ws[i] @ b @ ws[i].T
        full = np.empty((p_size, p_size))
        full[np.ix_(si, si)] = cov_ss
        full[np.ix_(li, si)] = cov_js
        full[np.ix_(si, li)] = cov_js.T
        full[np.ix_(li, li)] = cov_jj
        out.append(0.5 * (full + full.T))
    return out, True
