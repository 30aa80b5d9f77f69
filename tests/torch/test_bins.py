"""Up / latitude classification bins and the losses built on them."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from hypothesis import given  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import pfields as pf  # noqa: E402
from pfields import torch as pft  # noqa: E402


def test_up_round_trip_on_bin_centres() -> None:
    k = torch.arange(72)
    up = pft.decode_up_bins(k, dtype=torch.float64)
    torch.testing.assert_close(torch.linalg.vector_norm(up, dim=-1), torch.ones(72).double())
    assert torch.equal(pft.encode_up_bins(up), k)
    # scaled vectors bin the same (only the direction matters)
    assert torch.equal(pft.encode_up_bins(3.5 * up), k)


def test_up_bin_angles_follow_the_official_formula() -> None:
    # bin 36 ↔ angle 0 (pointing +x); bin 0 ↔ -180° (pointing -x); upright (0, -1) → bin 18
    up = torch.tensor([[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0], [0.0, 1.0]], dtype=torch.float64)
    assert pft.encode_up_bins(up).tolist() == [36, 0, 18, 54]
    torch.testing.assert_close(
        pft.decode_up_bins(torch.tensor([36, 18]), dtype=torch.float64),
        torch.tensor([[1.0, 0.0], [0.0, -1.0]], dtype=torch.float64),
        atol=1e-15,
        rtol=0,
    )


@given(angle_deg=st.floats(-179.99, 179.99))
def test_up_encode_is_nearest_bin(angle_deg: float) -> None:
    t = math.radians(angle_deg)
    up = torch.tensor([math.cos(t), math.sin(t)], dtype=torch.float64)
    k = int(pft.encode_up_bins(up))
    centre = 5.0 * k - 180.0
    diff = (angle_deg - centre + 180.0) % 360.0 - 180.0
    assert abs(diff) <= 2.5 + 1e-9


def test_up_boundaries_and_wrap() -> None:
    # angles (after the +180 shift) of 2.4° and 2.6° fall either side of the 0/1 boundary;
    # 357.6° wraps to bin 0
    shifted = torch.tensor([2.4, 2.6, 357.6, 357.4], dtype=torch.float64)
    t = torch.deg2rad(shifted - 180.0)
    up = torch.stack([torch.cos(t), torch.sin(t)], dim=-1)
    assert pft.encode_up_bins(up).tolist() == [0, 1, 0, 71]


def test_up_invalid_class() -> None:
    up = torch.tensor([[0.0, 0.0], [math.nan, 1.0], [0.0, 1e-30]], dtype=torch.float64)
    assert pft.encode_up_bins(up).tolist() == [72, 72, 54]
    dec = pft.decode_up_bins(torch.tensor([72, 5]))
    assert dec[0].tolist() == [0.0, 0.0]
    assert float(torch.linalg.vector_norm(dec[1])) == pytest.approx(1.0)
    with pytest.raises(pf.InvalidInputError, match=r"classes in \[0, 72\]"):
        pft.decode_up_bins(torch.tensor([73]))
    with pytest.raises(pf.InvalidTypeError, match="integer tensor"):
        pft.decode_up_bins(torch.tensor([1.0]))
    with pytest.raises(pf.InvalidInputError, match=r"shape \(\.\.\., 2\)"):
        pft.encode_up_bins(torch.zeros(4, 3))


def test_latitude_round_trip_on_bin_centres() -> None:
    k = torch.arange(180)
    lat = pft.decode_latitude_bins(k, dtype=torch.float64)
    torch.testing.assert_close(torch.rad2deg(lat), k.double() - 89.5)
    assert torch.equal(pft.encode_latitude_bins(lat), k)


def test_latitude_boundary_goes_to_lower_bin() -> None:
    b = torch.arange(-89, 90, dtype=torch.float64)  # the 179 boundaries
    lat = torch.deg2rad(b)
    exact = torch.rad2deg(lat) == b  # boundaries that survive the radian round trip
    assert exact.sum() > 150
    k = pft.encode_latitude_bins(lat[exact])
    # boundary b separates bins b + 89 (below, (b−1, b]) and b + 90: it goes to the lower
    assert torch.equal(k, (b[exact] + 89).long())
    # just above the boundary: the upper bin
    # 1e-12 rad (≈ 6e-11°) either side of every boundary: the upper / the lower bin
    assert torch.equal(pft.encode_latitude_bins(lat + 1e-12), (b + 90).long())
    assert torch.equal(pft.encode_latitude_bins(lat - 1e-12), (b + 89).long())


def test_latitude_extremes_and_ignore() -> None:
    lat = torch.tensor([-math.pi / 2, math.pi / 2, math.nan, 0.0], dtype=torch.float64)
    assert pft.encode_latitude_bins(lat).tolist() == [0, 179, -1, 89]
    dec = pft.decode_latitude_bins(torch.tensor([-1, 0]))
    assert math.isnan(float(dec[0]))
    with pytest.raises(pf.InvalidInputError, match=r"classes in \[0, 179\]"):
        pft.decode_latitude_bins(torch.tensor([180]))


def test_soft_decoding() -> None:
    # two equal peaks at bins 10 and 12 → soft decode lands on bin 11's direction / centre
    up_logits = torch.full((1, 73, 1, 1), -30.0, dtype=torch.float64)
    up_logits[0, [10, 12]] = 5.0
    up, conf = pft.decode_up_logits(up_logits, soft=True)
    torch.testing.assert_close(up[0, 0, 0], pft.decode_up_bins(torch.tensor(11)).double())
    hard, _ = pft.decode_up_logits(up_logits)
    assert int(pft.encode_up_bins(hard)[0, 0, 0]) in (10, 12)
    assert float(conf) == pytest.approx(0.5, abs=1e-9)
    lat_logits = torch.full((1, 180, 1, 1), -30.0, dtype=torch.float64)
    lat_logits[0, [100, 103]] = 2.0
    lat, conf = pft.decode_latitude_logits(lat_logits, soft=True)
    assert math.degrees(float(lat)) == pytest.approx(101.5 - 89.5, abs=1e-9)
    # invalid arg-max → zero vector in both modes
    up_logits[0, 72] = 9.0
    for soft in (False, True):
        up, _ = pft.decode_up_logits(up_logits, soft=soft)
        assert up.abs().sum() == 0
    with pytest.raises(pf.InvalidInputError, match="logits must have shape"):
        pft.decode_up_logits(torch.zeros(1, 72, 2, 2))


def test_cross_entropy_loss_ignores_invalid() -> None:
    cam = pf.Pinhole.from_degrees(12, 8, vfov_deg=60, pitch_deg=10)
    field = pf.perspective_field(cam)
    up = np.array(field.up)
    lat = np.array(field.latitude)
    up[0, 0] = np.nan
    lat[0, 0] = np.nan
    target = pf.PerspectiveField(up, lat)
    g = torch.Generator().manual_seed(0)
    up_logits = torch.randn(1, 73, 8, 12, generator=g)
    lat_logits = torch.randn(1, 180, 8, 12, generator=g)
    loss = pft.perspective_loss(up_logits, lat_logits, target)
    # independent route: per-pixel log-softmax at the encoded labels, mean over valid pixels
    up_lab = pft.encode_up_bins(torch.from_numpy(np.nan_to_num(up)))
    lat_lab = pft.encode_latitude_bins(torch.from_numpy(lat))
    valid = torch.from_numpy(np.array(target.valid))
    lu = -torch.log_softmax(up_logits[0], 0).gather(0, up_lab.clamp(max=72)[None])[0]
    ll = -torch.log_softmax(lat_logits[0], 0).gather(0, lat_lab.clamp(min=0)[None])[0]
    expected = lu[valid].mean() + ll[valid].mean()
    torch.testing.assert_close(loss, expected)
    # perfect logits → loss ≈ 0
    perfect_up = 50.0 * torch.nn.functional.one_hot(up_lab, 73).permute(2, 0, 1)[None].float()
    perfect_lat = 50.0 * torch.nn.functional.one_hot(lat_lab.clamp(min=0), 180)
    perfect_lat = perfect_lat.permute(2, 0, 1)[None].float()
    assert float(pft.perspective_loss(perfect_up, perfect_lat, target)) < 1e-6
    with pytest.raises(pf.InvalidInputError, match="up_logits must have shape"):
        pft.perspective_loss(up_logits[..., :6], lat_logits, target)


def test_regression_loss() -> None:
    cam = pf.Pinhole.from_degrees(12, 8, vfov_deg=60, roll_deg=5)
    field = pf.perspective_field(cam)
    up_gt, lat_gt = pft.field_targets(field)
    up = up_gt.permute(0, 3, 1, 2)
    s = torch.sin(lat_gt)[:, None]
    assert float(pft.perspective_regression_loss(up, s, field)) < 1e-12
    loss = pft.perspective_regression_loss(-up, s + 0.5, field)
    # ‖−u − u‖² = 4 per pixel; (0.5)² per pixel
    assert float(loss) == pytest.approx(4.0 + 0.25, rel=1e-6)


def test_param_targets_and_loss() -> None:
    cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=9, pitch_deg=-18, cx=40.0)
    t = pft.param_targets([cam, cam])
    assert t.shape == (2, 5)
    np.testing.assert_allclose(t[0, :2].numpy(), [0.1, -0.2], atol=1e-6)
    # FoV* of an off-centre (in x) pinhole: rays through (W/2, 0), (W/2, H)
    f, a = cam.fy, 32.0 - 40.0
    p, q = np.array([a, -24.0, f]), np.array([a, 24.0, f])
    gv = math.acos(p @ q / (np.linalg.norm(p) * np.linalg.norm(q)))
    assert float(t[0, 2]) == pytest.approx(gv / (math.pi / 2), rel=1e-6)
    assert float(t[0, 3]) == pytest.approx(40 / 64 - 0.5)
    pred = t + torch.tensor([0.1, -0.1, 0.2, 0.3, -0.3])
    assert float(pft.param_loss(pred, t)) == pytest.approx(0.2, rel=1e-5)
    assert float(pft.param_loss(pred, t, centered=True)) == pytest.approx(0.4 / 5, rel=1e-5)
    with pytest.raises(pf.InvalidInputError, match=r"shape \(B, 5\)"):
        pft.param_loss(pred[:, :3], t[:, :3])
