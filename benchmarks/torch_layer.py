"""Benchmarks of pfields.torch: differentiable fields, and the full networks on the CPU.

Run: ``python benchmarks/torch_layer.py [threads]`` (needs torch). Prints a Markdown table
of medians.
(Not named ``torch.py``: that would shadow the torch package.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, table

import pfields as pf
from pfields import torch as pft


def _field_rows(w: int, h: int) -> list[list[str]]:
    cam = pf.Pinhole.from_degrees(w, h, vfov_deg=60, roll_deg=10, pitch_deg=-20)
    p64 = pft.params_from_camera(cam)
    p32 = p64.float().requires_grad_(True)
    tensor_cam = pf.stack([cam], like=p64)

    def numpy_field() -> object:
        return pf.perspective_field(cam)

    def torch_field() -> object:
        return pft.perspective_field(p64, height=h, width=w)

    def torch_backward() -> None:
        up, lat = pft.perspective_field(p32, height=h, width=w)
        (up.sum() + lat.sum()).backward()

    def torch_generic() -> object:
        return pf.perspective_field(tensor_cam, method="finite_difference")

    return [
        [f"numpy perspective_field {w}×{h} (float64)", f"{median_ms(numpy_field):.2f}"],
        [f"torch perspective_field {w}×{h} (float64)", f"{median_ms(torch_field):.2f}"],
        [f"torch field + backward {w}×{h} (float32)", f"{median_ms(torch_backward):.2f}"],
        [f"torch generic, finite differences {w}×{h}", f"{median_ms(torch_generic):.2f}"],
    ]


def _network_rows(version: str, image: np.ndarray) -> list[list[str]]:
    net = pft.PerspectiveNet(version).eval()
    x = net.preprocess([image])

    def forward() -> None:
        with torch.no_grad():
            net(x)

    def predict() -> None:
        net.predict(image)

    return [
        [f"{version} forward 1×3×320×320", f"{median_ms(forward, repeat=3):.0f}"],
        [f"{version} predict 640×480 image", f"{median_ms(predict, repeat=3):.0f}"],
    ]


def main() -> None:
    if len(sys.argv) > 1:
        torch.set_num_threads(int(sys.argv[1]))  # e.g. `python benchmarks/torch_layer.py 1`
    rows: list[list[str]] = []
    for w, h in [(320, 320), (1280, 960)]:
        rows += _field_rows(w, h)
    image = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    for version in ("PersNet-360Cities", "Paramnet-360Cities-edina-uncentered"):
        rows += _network_rows(version, image)
    print(f"{machine()}, torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(table(["operation", "median ms"], rows))


if __name__ == "__main__":
    main()
