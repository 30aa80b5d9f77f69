"""The pinhole residual kernel in blocks: the same numbers as one pass over every sample."""

import numpy as np
import pytest

import pfields as pf
from pfields.calibration import perturb_field
from pfields.calibration import pinhole as kernel
from pfields.calibration.problem import Problem
from pfields.calibration.samples import make_samples


@pytest.mark.parametrize(("separate", "cx", "cy"), [(False, True, True), (True, False, True)])
def test_blocks_equal_one_pass_bit_for_bit(monkeypatch, separate, cx, cy):
    w, h = 97, 61  # 5917 samples: blocks of 1000 leave a short last one
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=70, roll_deg=10, pitch_deg=-20, cx=40, cy=35)
    samples = make_samples(perturb_field(pf.perspective_field(cam), 0), None, None, None, 0.5)
    problem = Problem(pf.Pinhole, w, h, separate, cx, cy, w / 2, h / 2)
    theta = problem.pack_camera(cam) + 0.01
    blocked = []
    for block in (1000, samples.count):
        monkeypatch.setattr(kernel, "_BLOCK", block)
        blocked.append(kernel.pinhole_residuals(problem, samples, theta, jacobian=True))
    (r1, j1), (r2, j2) = blocked
    assert np.array_equal(r1, r2)
    assert j1 is not None
    assert j2 is not None
    assert j1.shape == (2 * samples.count, problem.size)
    assert np.array_equal(j1, j2)
    assert np.array_equal(kernel.pinhole_residuals(problem, samples, theta)[0], r1)
