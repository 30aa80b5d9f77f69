"""How much rounding moves the held widening: ``python benchmarks/held_stability.py [--trials N]``.

Issue 25 (session 33): on RADIAL's noisy fits the widened standard errors moved by 22 %
and 43 % when the held columns came from another (equal to 1e-12) unprojection route.
This fits the Brown–Conrady cameras of the noisy zoo (``tests/calibration/test_implicit.py``:
160×120, ``perturb_field`` seeds 1 and 2, the default estimate set of each row and loss),
then repeats the widening (``held.held_widening``) with the fit's columns ``J`` and
``J_h`` multiplied by ``1 + 1e-12 ε`` (``ε`` standard normal, new for each of ``--trials``
repetitions) and prints, per fit, the widened standard errors of roll, pitch and the log
focal and the largest relative change of any widened standard error over the trials.
The perturbation enters through ``held.held_columns`` (replaced for the trials): the
widening's every later step sees it.

``--coverage N``: instead, the coverage of the widened standard errors on ``N`` cameras a
row (SIMPLE_RADIAL, RADIAL, OPENCV with the zoo's estimate sets; roll ±0.3, pitch ±0.4,
the principal point ±5 px about the centre; ``perturb_field``'s default noise, smooth
with outliers; the lens's held terms at 0): the fraction of roll and pitch errors, and of
every estimated parameter's, within 1 and 2 standard errors (68 % and 95 % if honest),
and of every parameter's within 1 and 2 unwidened ones.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, table

import pfields as pf
from pfields.calibration import held, perturb_field, prepare

W, H = 160, 120
POSE = {"roll": math.radians(8), "pitch": math.radians(-15), "cx": 83.0, "cy": 56.5}
RADIAL = {"k1": -0.2, "k2": 0.04}
TANGENTIAL = {"p1": 1e-3, "p2": -8e-4}
HIGHER = {"k3": 0.01, "k4": 0.05, "k5": -0.01, "k6": 0.005}
#: (label, own parameters of the lens, estimated): the zoo's Brown–Conrady rows
CASES = [
    ("SIMPLE_RADIAL", {"k1": -0.18}, ("k1",)),
    ("RADIAL", RADIAL, tuple(RADIAL)),
    ("OPENCV", {**RADIAL, **TANGENTIAL}, (*RADIAL, *TANGENTIAL)),
    (
        "FULL_OPENCV",
        {**RADIAL, **TANGENTIAL, **HIGHER},
        (*RADIAL, *TANGENTIAL, *HIGHER),
    ),
]
#: calibrate's defaults (``tests/calibration/conftest.py``'s ``SETUP_DEFAULTS``)
DEFAULTS: dict[str, Any] = {
    "estimate_principal_point": True,
    "separate_focals": False,
    "weights": None,
    "mask": None,
    "loss": "cauchy",
    "loss_scale": prepare.DEFAULT_LOSS_SCALE,
    "initial": None,
    "max_pixels": 4096,
    "up_weight": 0.5,
    "max_iterations": 200,
    "priors": None,
}


def perturbing(
    route: Callable[..., held.HeldColumns], rng: np.random.Generator, relative: float
) -> Callable[..., held.HeldColumns]:
    """``route`` with its ``J`` and ``J_h`` multiplied by ``1 + relative · ε``."""

    def perturbed(*args: Any, **kwargs: Any) -> held.HeldColumns:
        c = route(*args, **kwargs)
        j, jh = (m * (1 + relative * rng.standard_normal(m.shape)) for m in (c.jacobian, c.held))
        return held.HeldColumns(j, jh, c.influence, c.curvature)

    return perturbed


def stderr(plain: np.ndarray, widening: held.HeldWidening) -> np.ndarray:
    """The widened standard errors (in the units of ``Problem.names``)."""
    out: np.ndarray = np.sqrt(np.diagonal(plain + widening.covariance))
    return out


def coverage(count: int) -> None:
    """The ``--coverage`` table (module docstring)."""
    rows = []
    for label, own, estimate in CASES[:3]:
        rng = np.random.default_rng(0)
        widened, plain = [], []
        for _ in range(count):
            pose = {
                "roll": rng.uniform(-0.3, 0.3),
                "pitch": rng.uniform(-0.4, 0.4),
                "cx": 80 + rng.uniform(-5, 5),
                "cy": 60 + rng.uniform(-5, 5),
            }
            camera = pf.BrownConrady.from_fov(W, H, 1.2, **pose, **own)
            field = perturb_field(pf.perspective_field(camera), rng)
            res = pf.calibrate(field, model="brown_conrady", estimate=estimate)
            fit = res.camera
            assert isinstance(fit, pf.BrownConrady)
            truth = {**pose, "log_focal": math.log(camera.fy), **own}
            value = {
                "roll": fit.roll,
                "pitch": fit.pitch,
                "log_focal": math.log(fit.fy),
                "cx": fit.cx,
                "cy": fit.cy,
                **{k: float(getattr(fit, k)) for k in own},
            }
            error = np.abs([value[k] - truth[k] for k in res.parameter_names])
            widened.append(error / np.sqrt(np.diagonal(res.covariance)))
            unwidened = np.diagonal(res.covariance - res.held_covariance)
            plain.append(error / np.sqrt(np.maximum(unwidened, 0.0)))
            print(f"  {label} camera {len(widened) - 1} done", file=sys.stderr, flush=True)
        z, z0 = np.array(widened), np.array(plain)
        share = [100 * float(np.mean(a < k)) for a in (z[:, :2], z, z0) for k in (1, 2)]
        rows.append([label, str(count), *(f"{v:.0f} %" for v in share)])
    print(f"{machine()}; perturb_field's default noise, the lens's held terms at 0")
    print()
    header = ["model", "cameras", "roll, pitch 1σ", "2σ", "all 1σ", "2σ"]
    print(table([*header, "unwidened all 1σ", "2σ"], rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--relative", type=float, default=1e-12, help="the perturbation")
    parser.add_argument("--coverage", type=int, default=0, help="cameras a row (see above)")
    args = parser.parse_args()
    if args.coverage:
        coverage(args.coverage)
        return
    own_route = held.held_columns
    rows = []
    for label, own, estimate in CASES:
        camera = pf.BrownConrady.from_fov(W, H, 1.2, **own, **POSE)
        for seed in (1, 2):
            field = perturb_field(pf.perspective_field(camera), seed)
            setup = prepare.prepare(field, "brown_conrady", estimate=estimate, **DEFAULTS)
            _, fitted = prepare.solve_image(setup, prepare.best_starts(setup))
            assert fitted is not None
            spread = held.check_held_spread("typical", setup.problem)
            unc = fitted.uncertainty
            args_of = (fitted.fit, fitted.theta, unc, spread, fitted.point.theta)

            base = stderr(unc.covariance, held.held_widening(*args_of))
            rng = np.random.default_rng(0)
            change = 0.0
            for _ in range(args.trials):
                held.held_columns = perturbing(own_route, rng, args.relative)
                try:
                    moved = stderr(unc.covariance, held.held_widening(*args_of))
                finally:
                    held.held_columns = own_route
                change = max(change, float(np.abs(moved / base - 1).max()))
            names = setup.problem.names
            se = [f"{base[names.index(n)]:.4g}" for n in ("roll", "pitch", "log_focal")]
            rows.append([label, str(seed), str(len(spread)), *se, f"{change:.2g}"])
            print(f"  {label} seed {seed} done", file=sys.stderr, flush=True)
    print(f"{machine()}; the held columns × (1 + {args.relative:g} ε), {args.trials} trials a fit")
    print()
    header = ["model", "seed", "held", "roll SE", "pitch SE", "log focal SE", "max rel change"]
    print(table(header, rows))


if __name__ == "__main__":
    main()
