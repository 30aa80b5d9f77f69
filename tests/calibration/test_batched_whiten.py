"""``calibrate_batch(..., whiten=True)``: not on the batched route, and it says so."""

import pytest

import pfields as pf
from pfields.calibration import calibrate_batch
from pfields.errors import InvalidInputError


def test_whiten_is_refused_with_the_way_to_do_it() -> None:
    cams = [pf.Pinhole.from_fov(48, 32, 1.0, roll=r) for r in (0.1, -0.2)]
    fields = pf.perspective_field(pf.stack(cams))
    assert calibrate_batch(fields, whiten=False).converged.all()
    with pytest.raises(InvalidInputError, match=r"whiten=True.*pfields.calibrate\(field, whiten"):
        calibrate_batch(fields, whiten=True)
