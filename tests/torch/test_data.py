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

from .conftest import sampled_models  # noqa: E402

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


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory, panorama: np.ndarray) -> Path:
    from pfields import dataset as pds

    src = tmp_path_factory.mktemp("src")
    pf.write_image(src / "p.png", panorama)
    out = tmp_path_factory.mktemp("out")
    config = pds.DatasetConfig(views_per_panorama=4, width=32, height=24, fields="none")
    pds.generate(config, src, out, progress=False)
    return out


def test_dataset_views_serve_a_generated_dataset(dataset_dir: Path) -> None:
    from pfields import dataset as pds

    views = pds.open(dataset_dir)
    data = pft.DatasetViews(views)
    assert len(data) == 4
    item = data[1]
    view = views[1]
    np.testing.assert_array_equal(
        item["image"].numpy(), view.image[..., ::-1].transpose(2, 0, 1).astype(np.float32)
    )
    exact = pf.perspective_field(view.camera, dtype=np.float32)  # recomputed: fields="none"
    np.testing.assert_array_equal(item["up"].numpy(), exact.up)
    np.testing.assert_array_equal(item["latitude"].numpy(), exact.latitude)
    torch.testing.assert_close(item["params"], pft.param_targets(view.camera)[0])
    # two lines from the folder to batches, with DataLoader workers giving the same data
    loader = torch.utils.data.DataLoader(pft.DatasetViews(pds.open(dataset_dir)), batch_size=2)
    batch = next(iter(loader))
    assert batch["image"].shape == (2, 3, 24, 32)
    parallel = torch.utils.data.DataLoader(data, batch_size=2, num_workers=2)
    assert torch.equal(next(iter(parallel))["image"], batch["image"])


def test_dataset_views_augment_image_field_and_camera(dataset_dir: Path) -> None:
    from pfields import dataset as pds

    def augment(rng: np.random.Generator, w: int, h: int) -> pf.transforms.Transform:
        return pf.transforms.random_crop(rng, w, h)

    views = pds.open(dataset_dir)
    data = pft.DatasetViews(views, augment=augment, seed=4)
    image, field, camera = data.sample(0)
    crop = augment(np.random.default_rng([4, 0]), 32, 24)
    np.testing.assert_array_equal(image, crop.image(views[0].image))
    assert camera == crop.camera(views[0].camera)
    assert field.shape == (24, 32)
    item = data[0]
    torch.testing.assert_close(item["params"], pft.param_targets(camera)[0])
    with pytest.raises(IndexError):
        data.sample(4)
    with pytest.raises(pf.InvalidInputError, match="color must be"):
        pft.DatasetViews(views, color="hsv")


def test_dataset_views_put_16_bit_and_float_views_on_0_255() -> None:
    camera = pf.Pinhole.from_degrees(8, 6, vfov_deg=60)
    field = pf.perspective_field(camera, dtype=np.float32)

    class View:
        def __init__(self, image: np.ndarray) -> None:
            self.image, self.field, self.camera = image, field, camera

    base = np.random.default_rng(0).integers(0, 256, (6, 8, 3)).astype(np.uint8)
    items = pft.DatasetViews(
        [View(base), View(base.astype(np.uint16) * 257), View(base.astype(np.float32) / 255)]
    )
    expected = items[0]["image"]
    torch.testing.assert_close(items[1]["image"], expected, rtol=0, atol=1e-4)
    torch.testing.assert_close(items[2]["image"], expected, rtol=0, atol=1e-4)


@pytest.mark.parametrize("model", sampled_models())
def test_batch_fields_of_any_model(panorama: np.ndarray, model: str) -> None:
    # fields="batch": items carry their camera; the targets computed from the collated
    # cameras are the exact fields the items of fields="item" carry (to their float32)
    kwargs = {"width": 32, "height": 32, "model": model, "seed": 5}
    per_item = pft.PanoramaViews([panorama], 4, **kwargs)
    per_batch = pft.PanoramaViews([panorama], 4, fields="batch", **kwargs)
    item = per_batch[1]
    assert "up" not in item
    assert "latitude" not in item
    camera = per_item.sample(1)[2]
    assert item["camera"] == camera
    assert camera.model == model
    np.testing.assert_array_equal(item["image"].numpy(), per_item[1]["image"].numpy())
    loader = torch.utils.data.DataLoader(per_batch, batch_size=4, collate_fn=pft.collate_views)
    batch = next(iter(loader))
    assert batch["image"].shape == (4, 3, 32, 32)
    assert len(batch["camera"]) == 4
    up, lat = pft.field_targets(batch["camera"], dtype=torch.float64)
    items = next(iter(torch.utils.data.DataLoader(per_item, batch_size=4)))
    assert torch.equal(torch.isfinite(lat), torch.isfinite(items["latitude"]))
    ok = torch.isfinite(lat)
    # the items' NumPy float32 fields are within 2e-5 rad of float64 (docs/fields.md)
    assert (lat - items["latitude"].double())[ok].abs().max() < 2e-5
    assert (up - items["up"].double())[ok].abs().max() < 2e-5
    torch.testing.assert_close(batch["params"], items["params"])
    net = pft.PerspectiveNet.tiny(input_size=32)
    out = net(batch["image"])
    loss = pft.perspective_loss(out["up"], out["latitude"], batch["camera"])
    loss.backward()
    assert torch.isfinite(loss)


def test_dataset_views_batch_fields(dataset_dir: Path) -> None:
    from pfields import dataset as pds

    views = pds.open(dataset_dir)
    data = pft.DatasetViews(views, fields="batch")
    item = data[2]
    assert item["camera"] == views[2].camera
    assert "up" not in item
    batch = pft.collate_views([data[0], data[1]])
    assert batch["camera"] == [views[0].camera, views[1].camera]
    assert batch["image"].shape == (2, 3, 24, 32)
    # cameras cross to DataLoader workers and back (pickled) unchanged
    loader = torch.utils.data.DataLoader(
        data, batch_size=2, num_workers=2, collate_fn=pft.collate_views
    )
    assert next(iter(loader))["camera"] == batch["camera"]
    with pytest.raises(pf.InvalidInputError, match="either every item"):
        pft.collate_views([data[0], pft.DatasetViews(views)[1]])
    with pytest.raises(pf.InvalidInputError, match=r"fields must be one of \('item', 'batch'\)"):
        pft.DatasetViews(views, fields="loader")


def test_panorama_views_check_the_model(panorama: np.ndarray) -> None:
    with pytest.raises(pf.InvalidInputError, match="model must be one of"):
        pft.PanoramaViews([panorama], 3, model="warped")
    with pytest.raises(pf.InvalidInputError, match="fields must be one of"):
        pft.PanoramaViews([panorama], 3, fields=None)  # type: ignore[arg-type]
