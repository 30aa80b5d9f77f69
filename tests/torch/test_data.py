"""PanoramaViews dataset and the tiny training example (smoke)."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pfields as pf  # noqa: E402
from pfields import torch as pft  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def panorama() -> np.ndarray:
    return pf.synthetic_panorama(256, 128, seed=3)


def test_items_are_exact_views(panorama: np.ndarray) -> None:
    ds = pft.PanoramaViews([panorama], 5, width=32, height=24, seed=7)
    assert len(ds) == 5
    item = ds[2]
    assert item["image"].shape == (3, 24, 32)
    assert item["image"].dtype == torch.float32
    assert item["up"].shape == (24, 32, 2)
    assert item["latitude"].shape == (24, 32)
    assert item["params"].shape == (5,)
    image, field, camera = ds.sample(2)
    # BGR tensor = the rendered RGB view reversed; the field is the camera's exact field
    np.testing.assert_array_equal(
        item["image"].numpy(), image[..., ::-1].transpose(2, 0, 1).astype(np.float32)
    )
    ref = pf.perspective_field(camera, dtype=np.float32)
    np.testing.assert_array_equal(field.up, ref.up)
    np.testing.assert_array_equal(item["up"].numpy(), ref.up)
    np.testing.assert_array_equal(item["latitude"].numpy(), ref.latitude)
    torch.testing.assert_close(item["params"], pft.param_targets(camera)[0])
    # deterministic in (seed, index)
    again = pft.PanoramaViews([panorama], 5, width=32, height=24, seed=7)[2]
    assert torch.equal(again["image"], item["image"])
    other = pft.PanoramaViews([panorama], 5, width=32, height=24, seed=8)[2]
    assert not torch.equal(other["up"], item["up"])
    with pytest.raises(IndexError):
        ds[5]


def test_augmentation_moves_image_field_and_camera(panorama: np.ndarray) -> None:
    def augment(rng: np.random.Generator, w: int, h: int) -> pf.transforms.Transform:
        return pf.transforms.random_crop(rng, w, h)

    ds = pft.PanoramaViews([panorama], 3, width=32, height=32, augment=augment, seed=1)
    image, field, camera = ds.sample(0)
    assert image.shape == (32, 32, 3)
    assert field.shape == (32, 32)
    # a quarter-area crop resized back doubles the focal length
    plain = pft.PanoramaViews([panorama], 3, width=32, height=32, seed=1).sample(0)[2]
    assert camera.fx == pytest.approx(2 * plain.fx)
    item = ds[0]
    torch.testing.assert_close(item["params"], pft.param_targets(camera)[0])


def test_dataloader_and_loss(panorama: np.ndarray) -> None:
    ds = pft.PanoramaViews([panorama], 4, width=32, height=32)
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=4)))
    assert batch["image"].shape == (4, 3, 32, 32)
    net = pft.PerspectiveNet.tiny(input_size=32)
    out = net(batch["image"])
    loss = pft.perspective_loss(out["up"], out["latitude"], (batch["up"], batch["latitude"]))
    loss.backward()
    assert torch.isfinite(loss)
    grads = [p.grad for p in net.parameters() if p.grad is not None]
    assert len(grads) == len(list(net.parameters()))


def test_bad_arguments(panorama: np.ndarray) -> None:
    with pytest.raises(pf.InvalidInputError, match="at least one panorama"):
        pft.PanoramaViews([], 3)
    with pytest.raises(pf.InvalidInputError, match="color must be"):
        pft.PanoramaViews([panorama], 3, color="hsv")
    with pytest.raises(pf.InvalidInputError, match=r"shape \(H, W, 3\)"):
        pft.PanoramaViews([panorama[..., 0]], 3)


def test_train_tiny_example_smoke(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    threads = torch.get_num_threads()
    monkeypatch.setattr(sys, "argv", ["train_tiny.py", "--steps", "3", "--batch", "2"])
    try:
        runpy.run_path(str(ROOT / "examples" / "train_tiny.py"), run_name="__main__")
    finally:
        torch.set_num_threads(threads)
    out = capsys.readouterr().out
    assert "step    3" in out
    assert "held-out APFD" in out
