"""PerspectiveNet / ParamNet: official state_dict layouts, loading, forward, predict."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

import pfields as pf  # noqa: E402
from pfields import torch as pft  # noqa: E402
from pfields.torch.nn import heads as heads_module  # noqa: E402
from pfields.torch.nn import versions  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data"
LAYOUTS = {
    "PersNet-360Cities": DATA / "state_dict_persnet_360cities.txt",
    "Paramnet-360Cities-edina-centered": DATA / "state_dict_paramnet_versions.txt",
    "Paramnet-360Cities-edina-uncentered": DATA / "state_dict_paramnet_versions.txt",
    "PersNet_Paramnet-GSV-centered": DATA / "state_dict_paramnet_versions.txt",
    "PersNet_Paramnet-GSV-uncentered": DATA / "state_dict_paramnet_versions.txt",
}
PARAM_COUNTS = {"state_dict_persnet_360cities.txt": 76_754_781}
PARAM_COUNTS["state_dict_paramnet_versions.txt"] = 104_570_504


def _read_layout(path: Path) -> tuple[list[tuple[str, str, str, str]], str]:
    lines = path.read_text().splitlines()
    rows = [tuple(line.split("\t")) for line in lines if not line.startswith("#")]
    return rows, lines[0]  # type: ignore[return-value]


def _layout(net: torch.nn.Module) -> list[tuple[str, str, str, str]]:
    params = {name for name, _ in net.named_parameters()}
    return [
        (
            k,
            str(tuple(v.shape)),
            str(v.dtype).removeprefix("torch."),
            "param" if k in params else "buffer",
        )
        for k, v in net.state_dict().items()
    ]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def nets() -> dict[str, pft.PerspectiveNet]:
    """One full-size network per version, built once for the module (random weights)."""
    torch.manual_seed(0)
    return {v: pft.PerspectiveNet(v).eval() for v in LAYOUTS}


@pytest.mark.slow
@pytest.mark.parametrize("version", sorted(LAYOUTS))
def test_state_dict_layout_matches_official(nets: dict, version: str) -> None:
    rows, header = _read_layout(LAYOUTS[version])
    mine = _layout(nets[version])
    assert mine == rows  # keys, order, shapes, dtypes, param/buffer
    n_params = sum(p.numel() for p in nets[version].parameters())
    assert n_params == PARAM_COUNTS[LAYOUTS[version].name]
    assert f"{len(rows)} tensors" in header
    assert f"{n_params} parameters" in header


def test_version_names_are_the_official_ones() -> None:
    assert set(pft.VERSIONS) == set(LAYOUTS)
    with pytest.raises(pf.InvalidInputError, match="version must be one of"):
        pft.PerspectiveNet("cvpr2023")


def _random_state(net: torch.nn.Module, seed: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    state = {}
    for k, v in net.state_dict().items():
        if v.is_floating_point():
            state[k] = torch.randn(v.shape, generator=g) * 0.02
            if k.endswith("running_var"):
                state[k] = state[k].abs() + 0.5
        else:
            state[k] = torch.randint(0, 100, v.shape, generator=g, dtype=v.dtype)
    return state


@pytest.mark.slow
def test_random_checkpoint_loads_strict(nets: dict, tmp_path: Path) -> None:
    a = nets["PersNet-360Cities"]
    b = nets["Paramnet-360Cities-edina-uncentered"]
    path_a, path_b = tmp_path / "a.pth", tmp_path / "b.pth"
    state_a, state_b = _random_state(a, 1), _random_state(b, 2)
    torch.save({"model": state_a, "iteration": 7}, path_a)
    torch.save({"model": state_b}, path_b)
    loaded = pft.PerspectiveNet.from_checkpoint(path_a, version="PersNet-360Cities")
    assert not loaded.training
    for k, v in loaded.state_dict().items():
        assert torch.equal(v, state_a[k]), k
    net = pft.PerspectiveNet.from_checkpoint(path_b, version="PersNet_Paramnet-GSV-centered")
    w = net.state_dict()["param_net.backbone.head.weight"]
    assert torch.equal(w, state_b["param_net.backbone.head.weight"])
    # the four ParamNet versions share layout B: the same weights load strictly into each
    for version, other in nets.items():
        if version != "PersNet-360Cities":
            saved = {k: v.clone() for k, v in other.state_dict().items()}
            other.load_state_dict(state_b, strict=True)
            other.load_state_dict(saved, strict=True)
    with pytest.raises(pf.FileFormatError, match="does not match version"):
        pft.PerspectiveNet.from_checkpoint(path_b, version="PersNet-360Cities")
    torch.save(state_a, tmp_path / "bare.pth")
    with pytest.raises(pf.FileFormatError, match='under "model"'):
        pft.PerspectiveNet.from_checkpoint(tmp_path / "bare.pth", version="PersNet-360Cities")
    (tmp_path / "junk.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(pf.FileFormatError, match="not a loadable torch checkpoint"):
        pft.PerspectiveNet.from_checkpoint(tmp_path / "junk.pth", version="PersNet-360Cities")


def test_layer_norm_eps_and_buffers(nets: dict) -> None:
    net = nets["PersNet_Paramnet-GSV-centered"]
    mit = net.backbone
    assert mit.block1[0].norm1.eps == 1e-6
    assert mit.block3[5].norm2.eps == 1e-6
    assert mit.norm4.eps == 1e-6
    assert mit.patch_embed2.norm.eps == 1e-5
    assert mit.block2[0].attn.norm.eps == 1e-5
    convnext = net.param_net.backbone
    assert convnext.norm.eps == 1e-6
    assert convnext.stages[2][4].norm.eps == 1e-6
    assert convnext.downsample_layers[0][1].eps == 1e-6
    assert net.pixel_mean.flatten().tolist() == pytest.approx([103.53, 116.28, 123.675])
    assert net.pixel_std.flatten().tolist() == [1.0, 1.0, 1.0]
    assert "pixel_mean" not in net.state_dict()


def test_residual_unit_adds_relu_of_input() -> None:
    torch.manual_seed(3)
    unit = heads_module.ResidualConvUnit(4)
    x = torch.randn(1, 4, 6, 6)
    x0 = x.clone()
    out = unit(x)
    relu = torch.relu(x0)
    expected = unit.conv2(torch.relu(unit.conv1(relu))) + relu
    torch.testing.assert_close(out, expected)
    assert torch.equal(x, x0)  # the input is not modified
    # the official forward: in-place ReLU, then `out + x`
    y = x0.clone()
    inplace = torch.nn.ReLU(inplace=True)
    official = inplace(y)
    official = unit.conv2(inplace(unit.conv1(official))) + y
    torch.testing.assert_close(out, official)


def test_fusion_block() -> None:
    torch.manual_seed(4)
    block = heads_module.FeatureFusionBlock(3)
    coarse, skip = torch.randn(1, 3, 4, 4), torch.randn(1, 3, 4, 4)
    out = block(coarse, skip)
    assert out.shape == (1, 3, 8, 8)
    expected = block.resConfUnit2(coarse + block.resConfUnit1(skip))
    expected = torch.nn.functional.interpolate(expected, scale_factor=2, mode="bilinear")
    torch.testing.assert_close(out, expected)


@pytest.mark.slow
def test_end_to_end_official_resolution(nets: dict) -> None:
    net = nets["PersNet-360Cities"]
    image = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    assert net.input_size == 320
    out = net.predict(image)
    assert isinstance(out, pft.Prediction)
    assert out.field.shape == (240, 320)
    assert out.camera is None
    assert out.confidence is not None
    assert out.confidence.shape == (240, 320)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _check_prediction(out: pft.Prediction, h: int, w: int, version: str) -> None:
    field = out.field
    assert isinstance(field, pf.PerspectiveField)
    assert field.shape == (h, w)
    v = field.valid
    norms = np.linalg.norm(field.up[v], axis=-1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-5)
    assert np.all(np.abs(field.latitude[v]) <= math.pi / 2)
    assert np.isnan(field.latitude[~v]).all()
    if pft.VERSIONS[version].classification:
        assert out.confidence is not None
        assert out.confidence.shape == (h, w)
        assert ((out.confidence >= 0) & (out.confidence <= 1)).all()
    else:
        assert out.confidence is None
    param = pft.VERSIONS[version].param
    if param is None:
        assert out.camera is None
        return
    assert "roll_deg" in out.raw_params
    if param == "centered":
        assert isinstance(out.camera, pf.Pinhole)
    elif out.camera is None:
        # random weights may put the principal point outside the image or ask for a FoV*
        # no focal length reaches: then, and only then, there is no camera
        p = out.raw_params
        gv = math.radians(min(max(p["general_vfov_deg"], 0.5), 179.5))
        with pytest.raises(pf.InvalidInputError):
            pf.cameras.focal_from_general_vfov(
                gv, w, h, (p["rel_cx"] + 0.5) * w, (p["rel_cy"] + 0.5) * h
            )
        return
    assert isinstance(out.camera, pf.Pinhole)
    assert (out.camera.width, out.camera.height) == (w, h)


@pytest.mark.parametrize("version", sorted(LAYOUTS))
def test_predict_sizes_and_colour_orders(nets: dict, version: str) -> None:
    net = nets[version]
    net.input_size = 64  # small input for speed (the architecture allows multiples of 32)
    try:
        rng = np.random.default_rng(1)
        sizes = [(37, 53), (64, 64), (90, 41)]
        images = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for h, w in sizes]
        outs = net.predict(images)
        assert isinstance(outs, list)
        for out, (h, w) in zip(outs, sizes, strict=True):
            _check_prediction(out, h, w, version)
        # one image alone gives the same as in the batch; the default order is RGB, so
        # the channels reversed with color="bgr" give the same
        single = net.predict(images[0])
        bgr = net.predict(np.ascontiguousarray(images[0][..., ::-1]), color="bgr")
        for other in (single, bgr):
            np.testing.assert_allclose(
                other.field.latitude, outs[0].field.latitude, atol=1e-5, equal_nan=True
            )
        if pft.VERSIONS[version].classification:
            soft = net.predict(images[1], soft=True)
            _check_prediction(soft, 64, 64, version)
    finally:
        net.input_size = 320


def test_predict_rejects_bad_images(nets: dict) -> None:
    net = nets["PersNet-360Cities"]
    with pytest.raises(pf.InvalidInputError, match=r"shape \(H, W, 3\)"):
        net.predict(np.zeros((10, 10), dtype=np.uint8))
    with pytest.raises(pf.InvalidTypeError, match="uint8 or float"):
        net.predict(np.zeros((10, 10, 3), dtype=np.int32))
    with pytest.raises(pf.InvalidInputError, match="color must be"):
        net.predict(np.zeros((10, 10, 3), dtype=np.uint8), color="hsv")
    with pytest.raises(pf.InvalidInputError, match="multiples of 32"):
        net(torch.zeros(1, 3, 40, 40))


def test_postprocess_rescales_up_to_the_original_aspect() -> None:
    # feed the exact field of the resized camera as a regression "network output": after
    # post-processing it must be the field of the original camera, up to the bilinear
    # interpolation error of a smooth field (< 2e-3 rad here)
    net = pft.PerspectiveNet.tiny("Paramnet-360Cities-edina-centered", input_size=64)
    h, w, s = 48, 96, 64
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=50, roll_deg=20, pitch_deg=15, cx=40.0)
    small = pf.Pinhole(
        s,
        s,
        cam.fx * s / w,
        cam.fy * s / h,
        cam.cx * s / w,
        cam.cy * s / h,
        roll=cam.roll,
        pitch=cam.pitch,
    )
    f = pf.perspective_field(small)
    up = torch.from_numpy(np.array(f.up, dtype=np.float32)).permute(2, 0, 1)[None]
    sin_lat = torch.sin(torch.from_numpy(np.array(f.latitude, dtype=np.float32)))[None, None]
    params = torch.tensor([[20 / 90, 15 / 90, 50 / 90, 0.0, 0.0]])
    out = net._postprocess({"up": up, "latitude": sin_lat, "params": params}, 0, h, w, False)
    ref = pf.perspective_field(cam)
    err = np.arctan2(np.abs(_cross(out.field.up, ref.up)), (out.field.up * ref.up).sum(-1))
    assert err.max() < 2e-3
    assert np.abs(out.field.latitude - ref.latitude).max() < 2e-3
    # without the (W/S, H/S) rescale the error would be large
    assert out.camera is not None
    assert out.camera.roll == pytest.approx(math.radians(20), abs=1e-6)
    assert out.camera.vfov == pytest.approx(math.radians(50), abs=1e-6)


def test_postprocess_classification_bins() -> None:
    net = pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=64)
    cam = pf.Pinhole.from_degrees(64, 64, vfov_deg=60, roll_deg=-10, pitch_deg=-25)
    f = pf.perspective_field(cam)
    up_lab = pft.encode_up_bins(torch.from_numpy(np.array(f.up)))
    lat_lab = pft.encode_latitude_bins(torch.from_numpy(np.array(f.latitude)))
    up_logits = 20.0 * torch.nn.functional.one_hot(up_lab, 73).permute(2, 0, 1)[None].float()
    lat_logits = 20.0 * torch.nn.functional.one_hot(lat_lab, 180).permute(2, 0, 1)[None].float()
    out = net._postprocess({"up": up_logits, "latitude": lat_logits}, 0, 64, 64, False)
    err = np.degrees(np.arctan2(np.abs(_cross(out.field.up, f.up)), (out.field.up * f.up).sum(-1)))
    assert err.max() <= 2.5 + 1e-3  # half a 5° bin
    assert np.degrees(np.abs(out.field.latitude - f.latitude)).max() <= 0.5 + 1e-3
    assert out.confidence is not None
    assert out.confidence.min() > 0.99


def test_param_camera_from_outputs() -> None:
    centred = pft.VERSIONS["PersNet_Paramnet-GSV-centered"]
    cam, params = versions.camera_of_params(
        torch.tensor([0.1, -0.2, 60 / 90, 0.3, 0.3]), 48, 64, centred
    )
    ref = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=9, pitch_deg=-18)
    assert cam is not None
    # the raw outputs are float32: 1e-6 relative
    for name in ("fx", "fy", "cx", "cy", "roll", "pitch"):
        assert getattr(cam, name) == pytest.approx(getattr(ref, name), rel=1e-6, abs=1e-7)
    assert params["vfov_deg"] == pytest.approx(60.0)
    uncentred = pft.VERSIONS["PersNet_Paramnet-GSV-uncentered"]
    cam, params = versions.camera_of_params(
        torch.tensor([0.1, -0.2, 60 / 90, 0.1, -0.05]), 48, 64, uncentred
    )
    assert cam is not None
    assert cam.cx == pytest.approx(0.6 * 64)
    assert cam.cy == pytest.approx(0.45 * 48)
    assert pf.general_vfov(cam) == pytest.approx(math.radians(60), abs=1e-7)  # float32 input


@pytest.mark.parametrize(
    ("w", "h", "cx", "cy"), [(64, 48, 32, 24), (64, 48, 50, 10), (30, 90, 2, 60)]
)
@pytest.mark.parametrize("gvfov_deg", [20.0, 60.0, 90.0])
def test_focal_from_general_vfov_round_trip(
    w: int, h: int, cx: float, cy: float, gvfov_deg: float
) -> None:
    g = math.radians(gvfov_deg)
    f = pf.cameras.focal_from_general_vfov(g, w, h, cx, cy)
    cam = pf.Pinhole(w, h, f, f, cx, cy)
    assert pf.general_vfov(cam) == pytest.approx(g, abs=1e-10)
    if (cx, cy) == (w / 2, h / 2):
        assert f == pytest.approx(h / (2 * math.tan(g / 2)), rel=1e-10)


def test_uncentered_paramnet_sees_a_64x64_nearest_resize() -> None:
    torch.manual_seed(5)
    net = pft.ParamNet(centered=False, depths=(1, 1, 1, 1), dims=(8, 16, 32, 64)).eval()
    x = torch.randn(1, 3, 64, 64)
    big = x.repeat_interleave(5, dim=2).repeat_interleave(5, dim=3)  # 320 × 320, blocks of 5
    with torch.no_grad():
        a = net(x[:, :2], x[:, 2:])
        b = net(big[:, :2], big[:, 2:])
    torch.testing.assert_close(a, b)
    centred = pft.ParamNet(centered=True, depths=(1, 1, 1, 1), dims=(8, 16, 32, 64)).eval()
    with torch.no_grad():
        assert centred(big[:, :2], big[:, 2:]).shape == (1, 5)


def test_preprocess_is_pillows_resize_of_the_bgr_image(nets: dict) -> None:
    image_module = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, (200, 150, 3), dtype=np.uint8)
    # the official inference(img_bgr): the BGR array resized by Pillow, as float32
    bgr = np.ascontiguousarray(img[..., ::-1])
    ref = np.asarray(image_module.fromarray(bgr).resize((320, 320), image_module.BILINEAR))
    net = nets["PersNet-360Cities"]
    mine = net.preprocess([img])[0].permute(1, 2, 0).numpy()
    assert mine.dtype == np.float32
    np.testing.assert_array_equal(mine, ref.astype(np.float32))
    np.testing.assert_array_equal(net.preprocess([bgr], color="bgr")[0], net.preprocess([img])[0])


def _up_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.abs(np.arctan2(_cross(a, b), (a * b).sum(-1))))


@pytest.mark.slow
@pytest.mark.parametrize("version", ["PersNet-360Cities", "PersNet_Paramnet-GSV-uncentered"])
def test_predict_agrees_with_the_official_pipeline_on_a_fixed_image(
    nets: dict, version: str
) -> None:
    # A fixed 640×480 photo-like image (a view of the built-in panorama). The official
    # pipeline: Pillow's bilinear resize of the BGR uint8 image to 320×320, as float32,
    # through the network and its post-processing. predict (RGB input, defaults) must
    # give the same fields to 0.05°; the float resize rounded once must not.
    image_module = pytest.importorskip("PIL.Image")
    cam = pf.Pinhole.from_degrees(640, 480, vfov_deg=60, roll_deg=5, pitch_deg=10)
    image = pf.render(pf.synthetic_panorama(1024, 512, seed=3), cam, yaw=0.7).image
    net = nets[version]
    bgr = np.ascontiguousarray(image[..., ::-1])
    small = np.asarray(image_module.fromarray(bgr).resize((320, 320), image_module.BILINEAR))
    x = torch.as_tensor(small.astype("float32").transpose(2, 0, 1))[None]
    with torch.no_grad():
        official = net._postprocess(net(x), 0, 480, 640, False)
    ours = net.predict(image)
    older = net.predict(image, resize="antialias")

    def disagreement(pred: pft.Prediction) -> float:
        both = pred.field.valid & official.field.valid
        up = _up_angle_deg(pred.field.up[both], official.field.up[both])
        lat = np.degrees(np.abs(pred.field.latitude[both] - official.field.latitude[both]))
        return float(max(up.max(), lat.max()))

    np.testing.assert_array_equal(ours.field.valid, official.field.valid)
    assert disagreement(ours) <= 0.05
    assert disagreement(older) > 0.05  # the test can tell the two pipelines apart
    if official.camera is not None:
        assert ours.camera == official.camera
    assert ours.raw_params == official.raw_params


def test_focal_from_general_vfov_limits() -> None:
    # cy = 10 of 48, cx = 50 of 64: even f → 0 spans only ≈ 93.7°
    with pytest.raises(pf.InvalidInputError, match="widest possible is 93"):
        pf.cameras.focal_from_general_vfov(math.radians(110), 64, 48, 50, 10)
    # cy = 60 below a 48-pixel image: the FoV* peaks at ≈ 41.8° (t = √(b1 b2))
    with pytest.raises(pf.InvalidInputError, match=r"widest possible is 41\.8"):
        pf.cameras.focal_from_general_vfov(1.0, 64, 48, 32, 60)
    uncentred = pft.VERSIONS["PersNet_Paramnet-GSV-uncentered"]
    cam, params = versions.camera_of_params(
        torch.tensor([0.0, 0.0, 1.5, 0.0, 0.7]), 48, 64, uncentred
    )
    assert cam is None
    assert params["rel_cy"] == pytest.approx(0.7)
    cam, _ = versions.camera_of_params(
        torch.tensor([math.nan, 0.0, 0.5, 0.0, 0.0]), 48, 64, uncentred
    )
    assert cam is None


def _calibrate():
    """``pf.calibrate`` when the calibrate helper is present (it lands on another branch)."""
    fn = getattr(pf, "calibrate", None)
    if fn is None or not callable(fn):
        try:
            from pfields.calibration import calibrate as fn
        except ImportError:
            return None
    return fn


@pytest.mark.skipif(_calibrate() is None, reason="pf.calibrate not on this branch")
def test_paramnet_plus_optimisation_pipeline() -> None:
    # "ParamNet + Opt": a prediction (here the exact field of a camera, fed through the
    # post-processing, with a ParamNet guess a few degrees off) refined by pf.calibrate
    net = pft.PerspectiveNet.tiny("Paramnet-360Cities-edina-centered", input_size=64)
    h, w, s = 48, 96, 64
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=50, roll_deg=20, pitch_deg=15)
    small = pf.Pinhole(
        s,
        s,
        cam.fx * s / w,
        cam.fy * s / h,
        cam.cx * s / w,
        cam.cy * s / h,
        roll=cam.roll,
        pitch=cam.pitch,
    )
    f = pf.perspective_field(small)
    up = torch.from_numpy(np.array(f.up, dtype=np.float32)).permute(2, 0, 1)[None]
    sin_lat = torch.sin(torch.from_numpy(np.array(f.latitude, dtype=np.float32)))[None, None]
    params = torch.tensor([[22 / 90, 13 / 90, 55 / 90, 0.0, 0.0]])
    out = net._postprocess({"up": up, "latitude": sin_lat, "params": params}, 0, h, w, False)
    assert out.camera is not None
    assert abs(out.camera.roll - cam.roll) > math.radians(1.9)
    res = _calibrate()(out.field, weights=out.confidence, initial=out.camera)
    assert res.success
    # the field is only accurate to the interpolation error (~1e-3 rad), so is the fit
    assert abs(res.camera.roll - cam.roll) < 2e-3
    assert abs(res.camera.pitch - cam.pitch) < 2e-3
    assert abs(res.camera.fy / cam.fy - 1) < 5e-3


def test_input_normalisation_and_float_images() -> None:
    torch.manual_seed(6)
    net = pft.PerspectiveNet.tiny(input_size=32).eval()
    mean = net.pixel_mean.expand(1, 3, 32, 32)
    with torch.no_grad():
        a = net(mean.clone())
        # the same network without normalisation buffers sees zeros
        net.pixel_mean.zero_()
        b = net(torch.zeros(1, 3, 32, 32))
    torch.testing.assert_close(a["up"], b["up"])
    torch.testing.assert_close(a["latitude"], b["latitude"])
    net.pixel_mean.copy_(torch.tensor([103.53, 116.28, 123.675]).view(3, 1, 1))
    img = np.random.default_rng(3).integers(0, 256, (40, 30, 3), dtype=np.uint8)
    # "antialias": one float resize whatever the input type
    as_uint8 = net.preprocess([img], resize="antialias")
    as_float = net.preprocess([img.astype(np.float64)], resize="antialias")
    torch.testing.assert_close(as_uint8, as_float)
    assert as_uint8.shape == (1, 3, 32, 32)
    # "official": a float image takes the official code's float route, a plain bilinear
    # interpolation in the image's precision (no antialiasing, no rounding)
    as_float = net.preprocess([img.astype(np.float64)])
    bgr = torch.from_numpy(img[..., ::-1].astype(np.float64).copy()).permute(2, 0, 1)[None]
    expected = torch.nn.functional.interpolate(
        bgr, size=(32, 32), mode="bilinear", align_corners=False
    ).float()
    torch.testing.assert_close(as_float, expected, rtol=0, atol=0)
    assert as_float.dtype == torch.float32
    # a constant image stays constant through every resize
    flat = np.full((50, 70, 3), 77, dtype=np.uint8)
    assert torch.all(net.preprocess([flat]) == 77)
    assert torch.all(net.preprocess([flat.astype(np.float32)]) == 77)
    antialiased = net.preprocess([flat], resize="antialias")
    torch.testing.assert_close(antialiased, torch.full_like(antialiased, 77.0), rtol=0, atol=1e-4)
    with pytest.raises(pf.InvalidInputError, match='resize must be "official" or "antialias"'):
        net.preprocess([flat], resize="pil")
