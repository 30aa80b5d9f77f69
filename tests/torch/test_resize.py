"""The official input resize: pfields' NumPy port against Pillow itself, value for value."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

import pfields as pf
from pfields.torch.nn import pil_bilinear_resize
from pfields.torch.nn import resize as resize_module


def _pillow():
    return pytest.importorskip("PIL.Image")


def _pillow_major() -> int:
    import PIL

    return int(PIL.__version__.split(".")[0])


def _vertical_first_in_this_pillow(h: int, w: int, oh: int, ow: int) -> bool:
    """Pillow ≥ 13 runs the vertical pass first when the height shrinks > 2× the width."""
    return _pillow_major() >= 13 and (h - oh) > 0 and (h - oh) > 2 * (w - ow)


def _reference(image: np.ndarray, oh: int, ow: int) -> np.ndarray:
    pil = _pillow()
    if image.ndim == 3 and image.shape[2] == 1:
        out = np.asarray(pil.fromarray(image[..., 0]).resize((ow, oh), pil.BILINEAR))
        return out[..., None]
    return np.asarray(pil.fromarray(image).resize((ow, oh), pil.BILINEAR))


def _mine(image: np.ndarray, oh: int, ow: int) -> np.ndarray:
    h, w = image.shape[:2]
    if w != ow and h != oh and _vertical_first_in_this_pillow(h, w, oh, ow):
        # the pass order of Pillow ≥ 13 for this shape, from the same two passes
        return resize_module._resample(resize_module._resample(image, 0, oh), 1, ow)
    return pil_bilinear_resize(image, oh, ow)


def test_equals_pillow_on_random_sizes_and_channels() -> None:
    rng = np.random.default_rng(0)
    for trial in range(200):
        h, w, oh, ow = (int(v) for v in rng.integers(1, 160, 4))
        channels = (None, 1, 3)[trial % 3]
        shape = (h, w) if channels is None else (h, w, channels)
        image = rng.integers(0, 256, shape, dtype=np.uint8)
        ref = _reference(image, oh, ow)
        mine = _mine(image, oh, ow)
        assert mine.dtype == np.uint8
        assert mine.shape == ref.shape
        np.testing.assert_array_equal(mine, ref, err_msg=f"{shape} -> {(oh, ow)}")


@pytest.mark.parametrize(
    ("h", "w"), [(480, 640), (640, 480), (3, 1000), (1000, 3), (320, 320), (1, 1), (321, 319)]
)
def test_equals_pillow_at_the_network_input_size(h: int, w: int) -> None:
    image = np.random.default_rng(h * w).integers(0, 256, (h, w, 3), dtype=np.uint8)
    np.testing.assert_array_equal(_mine(image, 320, 320), _reference(image, 320, 320))


def test_a_float_resize_rounded_once_differs_from_pillow() -> None:
    # why the port exists: the single-rounding antialiased resize is off by one level on
    # about a sixth of the values of a 640×480 image (the 16 %)
    torch = pytest.importorskip("torch")
    image = np.random.default_rng(1).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    t = torch.from_numpy(image.astype(np.float32)).permute(2, 0, 1)[None]
    once = torch.nn.functional.interpolate(
        t, size=(320, 320), mode="bilinear", align_corners=False, antialias=True
    )
    once = once.round()[0].permute(1, 2, 0).numpy()
    port = pil_bilinear_resize(image, 320, 320)
    differ = once != port
    assert 0.1 < differ.mean() < 0.25
    assert np.abs(once - port).max() == 1


def test_constant_images_stay_constant_and_identity_is_a_copy() -> None:
    flat = np.full((37, 53, 3), 200, dtype=np.uint8)
    assert (pil_bilinear_resize(flat, 320, 320) == 200).all()
    assert (pil_bilinear_resize(flat, 5, 7) == 200).all()
    same = pil_bilinear_resize(flat, 37, 53)
    np.testing.assert_array_equal(same, flat)
    assert not np.shares_memory(same, flat)


def test_rejects_bad_input() -> None:
    with pytest.raises(pf.InvalidTypeError, match="uint8"):
        pil_bilinear_resize(np.zeros((4, 4), dtype=np.float32), 2, 2)
    with pytest.raises(pf.InvalidInputError, match=r"shape \(H, W\)"):
        pil_bilinear_resize(np.zeros((4,), dtype=np.uint8), 2, 2)
    with pytest.raises(pf.InvalidInputError, match="height must be an integer ≥ 1; got 0"):
        pil_bilinear_resize(np.zeros((4, 4), dtype=np.uint8), 0, 2)
    with pytest.raises(pf.InvalidInputError, match="width must be an integer"):
        pil_bilinear_resize(np.zeros((4, 4), dtype=np.uint8), 2, 2.5)  # type: ignore[arg-type]
