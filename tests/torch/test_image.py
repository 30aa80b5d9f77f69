"""calibrate_image: a photo to its camera through a PerspectiveNet and pf.calibrate."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pfields as pf  # noqa: E402
from pfields import torch as pft  # noqa: E402
from pfields.torch.nn import perspective_net as pn  # noqa: E402
from pfields.torch.nn import versions  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _image(h: int = 48, w: int = 96, seed: int = 0) -> np.ndarray:
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=60, pitch_deg=5)
    return pf.render(pf.synthetic_panorama(256, 128, seed=seed), cam, yaw=0.3).image


def _exact_network(version: str, cam: pf.Pinhole, params: list[float]) -> pft.PerspectiveNet:
    """A tiny regression network whose output is the exact field of ``cam`` resized to the
    network's square input (and a chosen ParamNet output), whatever the image."""
    net = pft.PerspectiveNet.tiny(version, input_size=64)
    s = net.input_size
    small = pf.Pinhole(
        s,
        s,
        cam.fx * s / cam.width,
        cam.fy * s / cam.height,
        cam.cx * s / cam.width,
        cam.cy * s / cam.height,
        roll=cam.roll,
        pitch=cam.pitch,
    )
    f = pf.perspective_field(small)
    up = torch.from_numpy(np.array(f.up, dtype=np.float32)).permute(2, 0, 1)[None]
    sin_lat = torch.sin(torch.from_numpy(np.array(f.latitude, dtype=np.float32)))[None, None]
    raw = torch.tensor([params])
    seen = []

    def forward(images):
        seen.append(images)
        b = images.shape[0]
        return {"up": up.expand(b, -1, -1, -1), "latitude": sin_lat.expand(b, -1, -1, -1),
                "params": raw.expand(b, -1)}  # fmt: skip

    net.forward = forward  # type: ignore[method-assign]
    net.seen = seen  # type: ignore[attr-defined]
    return net


def test_recovers_the_camera_behind_the_predicted_field() -> None:
    # the network "predicts" the exact field of a rolled, pitched camera; ParamNet guesses
    # a few degrees off; the fit recovers the camera to the field's interpolation error
    h, w = 48, 96
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=50, roll_deg=20, pitch_deg=15)
    net = _exact_network(
        "Paramnet-360Cities-edina-centered", cam, [22 / 90, 13 / 90, 55 / 90, 0, 0]
    )
    result = pft.calibrate_image(_image(h, w), checkpoint=net)
    assert isinstance(result, pft.ImageCalibration)
    assert result.version == "Paramnet-360Cities-edina-centered"
    assert result.field.shape == (h, w)
    assert result.prediction.camera is not None
    assert abs(result.prediction.camera.roll - cam.roll) > math.radians(1.9)  # ParamNet's guess
    assert result.calibration.initial_camera == result.prediction.camera  # started there
    assert result.calibration.success
    fitted = result.camera
    assert isinstance(fitted, pf.Pinhole)
    assert abs(fitted.roll - cam.roll) < 2e-3
    assert abs(fitted.pitch - cam.pitch) < 2e-3
    assert abs(fitted.fy / cam.fy - 1) < 5e-3
    assert set(result.stderr) >= {"roll", "pitch", "vfov", "focal"}
    assert result.stderr == result.calibration.stderr
    # the network saw the official input: 64×64 BGR, the Pillow resize of the image
    (x,) = net.seen  # type: ignore[attr-defined]
    ref = net.preprocess([_image(h, w)])
    torch.testing.assert_close(x, ref, rtol=0, atol=0)


def test_equals_predict_then_calibrate_and_reads_files(tmp_path: Path) -> None:
    torch.manual_seed(0)
    net = pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=64).eval()
    image = _image(40, 56, seed=1)
    result = pft.calibrate_image(image, checkpoint=net, loss="linear")
    prediction = net.predict(image)
    assert isinstance(prediction, pft.Prediction)
    expected = pf.calibrate(prediction.field, weights=prediction.confidence, loss="linear")
    assert result.camera == expected.camera
    np.testing.assert_array_equal(result.field.latitude, prediction.field.latitude)
    assert result.prediction.confidence is not None
    # a file is read as RGB: the same result as the array
    path = pf.write_image(tmp_path / "photo.png", image)
    from_file = pft.calibrate_image(path, checkpoint=net, loss="linear")
    assert from_file.camera == result.camera
    # BGR arrays with color="bgr"
    bgr = pft.calibrate_image(image[..., ::-1], checkpoint=net, color="bgr", loss="linear")
    assert bgr.camera == result.camera
    # plain values for JSON
    d = json.loads(json.dumps(result.as_dict()))
    assert d["version"] == "PersNet-360Cities"
    assert (d["width"], d["height"]) == (56, 40)
    assert d["network_camera"] is None
    assert d["calibration"]["camera"]["model"] == "pinhole"


def test_grey_alpha_and_16_bit_images() -> None:
    torch.manual_seed(1)
    net = pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=32).eval()
    rgb = _image(32, 40, seed=2)
    base = pft.calibrate_image(rgb, checkpoint=net).field.latitude
    rgba = np.dstack([rgb, np.full(rgb.shape[:2], 7, np.uint8)])
    np.testing.assert_array_equal(pft.calibrate_image(rgba, checkpoint=net).field.latitude, base)
    wide = rgb.astype(np.uint16) * 257  # 16 bits holding the same levels
    np.testing.assert_array_equal(pft.calibrate_image(wide, checkpoint=net).field.latitude, base)
    grey = rgb[..., 1]
    a = pft.calibrate_image(grey, checkpoint=net).field.latitude
    b = pft.calibrate_image(np.repeat(grey[..., None], 3, 2), checkpoint=net).field.latitude
    np.testing.assert_array_equal(a, b)


def test_bad_inputs_name_the_argument(tmp_path: Path) -> None:
    net = pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=32).eval()
    with pytest.raises(pf.InvalidInputError, match="image must have shape"):
        pft.calibrate_image(np.zeros((4, 4, 2), np.uint8), checkpoint=net)
    with pytest.raises(pf.InvalidTypeError, match="image must be uint8, uint16 or float"):
        pft.calibrate_image(np.zeros((4, 4, 3), np.int32), checkpoint=net)
    with pytest.raises(pf.InvalidTypeError, match="checkpoint must be a checkpoint file"):
        pft.calibrate_image(np.zeros((4, 4, 3), np.uint8), checkpoint=3)  # type: ignore[arg-type]
    path = pf.write_image(tmp_path / "a.png", np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(pf.InvalidInputError, match='color must be "rgb" for an image file'):
        pft.calibrate_image(path, checkpoint=net, color="bgr")
    with pytest.raises(FileNotFoundError):
        pft.calibrate_image(path, checkpoint=tmp_path / "missing.pth")


def _save_tiny(tmp_path: Path, version: str, name: str) -> tuple[Path, dict]:
    torch.manual_seed(2)
    net = pft.PerspectiveNet.tiny(version)
    state = {k: v.clone() for k, v in net.state_dict().items()}
    path = tmp_path / name
    torch.save({"model": state}, path)
    return path, state


def test_version_from_the_released_file_name_or_the_weights(tmp_path: Path) -> None:
    for version in pft.VERSIONS.values():
        path, state = _save_tiny(tmp_path, version.name, version.checkpoint)
        net = pft.PerspectiveNet.from_checkpoint(path, **pn._TINY)
        assert net.version == version
        assert torch.equal(net.state_dict()[versions.UP_HEAD_KEY], state[versions.UP_HEAD_KEY])
    # renamed: the binned heads tell PersNet-360Cities; a ParamNet file needs version=
    path, _ = _save_tiny(tmp_path, "PersNet-360Cities", "mine.pth")
    assert pft.PerspectiveNet.from_checkpoint(path, **pn._TINY).version.name == "PersNet-360Cities"
    path, _ = _save_tiny(tmp_path, "PersNet_Paramnet-GSV-uncentered", "renamed.pth")
    with pytest.raises(pf.InvalidInputError, match=r"cannot tell the version of renamed\.pth"):
        pft.PerspectiveNet.from_checkpoint(path, **pn._TINY)
    net = pft.PerspectiveNet.from_checkpoint(
        path, version="PersNet_Paramnet-GSV-uncentered", **pn._TINY
    )
    assert net.version.param == "uncentered"
    # a released name that holds another version's weights is refused, not misread
    path, _ = _save_tiny(tmp_path, "PersNet-360Cities", "paramnet_gsv_rpf.pth")
    with pytest.raises(pf.FileFormatError, match="does not match version"):
        pft.PerspectiveNet.from_checkpoint(path, **pn._TINY)


@pytest.mark.slow
def test_from_an_image_file_and_a_full_size_checkpoint(tmp_path: Path) -> None:
    # the whole path as a user walks it: a photo file and the released file name, here
    # with random full-size weights (nothing is downloaded)
    torch.manual_seed(3)
    net = pft.PerspectiveNet("PersNet-360Cities")
    checkpoint = tmp_path / "cvpr2023.pth"
    torch.save({"model": net.state_dict()}, checkpoint)
    photo = pf.write_image(tmp_path / "photo.jpg", _image(120, 160, seed=4))
    result = pft.calibrate_image(photo, checkpoint=checkpoint)
    assert result.version == "PersNet-360Cities"
    assert result.field.shape == (120, 160)
    assert isinstance(result.calibration, pf.CalibrationResult)
    assert result.calibration.pixel_count > 0
    json.dumps(result.as_dict())


def test_save_checkpoint_records_the_version_and_architecture(tmp_path: Path) -> None:
    # a network pfields saves (here a tiny one, under a name that is no released file)
    # comes back whole: version, sizes, weights; the official "model" key is kept
    torch.manual_seed(4)
    for version in ("PersNet-360Cities", "PersNet_Paramnet-GSV-uncentered"):
        net = pft.PerspectiveNet.tiny(version, input_size=64)
        path = tmp_path / "mine.pth"
        net.save_checkpoint(path)
        assert set(torch.load(path, weights_only=True)) == {"model", "pfields"}
        back = pft.PerspectiveNet.from_checkpoint(path)
        assert back.version.name == version
        assert back.input_size == 64
        assert back.architecture == net.architecture
        state = back.state_dict()
        assert all(torch.equal(v, state[k]) for k, v in net.state_dict().items())
        assert pft.PerspectiveNet.from_checkpoint(path, **pn._TINY).version.name == version
        assert pft.PerspectiveNet.from_checkpoint(path, input_size=96).input_size == 96
        other = next(v for v in pft.VERSIONS if v != version)
        with pytest.raises(pf.InvalidInputError, match=f"records version '{version}'"):
            pft.PerspectiveNet.from_checkpoint(path, version=other)
    with pytest.raises(pf.InvalidInputError, match=r"\['dims'\] differ from it"):
        pft.PerspectiveNet.from_checkpoint(path, dims=(64, 128, 320, 512))
    torch.save({"model": {}, "pfields": {"version": 3}}, path)
    with pytest.raises(pf.FileFormatError, match='"pfields" must be a dict with "version"'):
        pft.PerspectiveNet.from_checkpoint(path)
