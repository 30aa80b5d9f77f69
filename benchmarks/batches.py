"""Benchmark: the fields of a batch of 16 cameras, one torch batch vs a NumPy loop.

For each model: 16 cameras at 320×240 (``pf.sample_cameras``: mixed focal, roll, pitch,
principal point and the model's own parameters), their fields as

- a loop of ``pf.perspective_field(camera)`` over the 16 plain cameras (the NumPy scalar
  path with its fast paths), in float64 and in float32;
- one ``pf.perspective_field(batch)`` of ``pf.stack(cameras, like=float32 tensor)`` (the
  generic route on torch), without and with a backward pass to every parameter.

Run: ``python benchmarks/batches.py [--threads 1] [--repeat 5] [model ...]`` (needs torch;
default models: pinhole and unified, the ones on the generic route on every branch).
Prints the machine, ``uptime`` and a Markdown table of medians.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_ms, table

import pfields as pf

#: Cameras per batch and image size.
BATCH, WIDTH, HEIGHT = 16, 320, 240


def _rows(model: str, repeat: int) -> list[str]:
    cameras = pf.sample_cameras(
        BATCH, 0, model=model, width=WIDTH, height=HEIGHT, principal_point_range=(-0.1, 0.1)
    )
    like = torch.empty(0, dtype=torch.float32)
    batch = pf.stack(cameras, like=like)
    names = [n for n in ("fx", "cx", "roll", "pitch") if hasattr(batch, n)]
    leaves = {n: getattr(batch, n).clone().requires_grad_(True) for n in names}
    graph = batch.replace(**leaves)

    def numpy64() -> object:
        return [pf.perspective_field(c) for c in cameras]

    def numpy32() -> object:
        return [pf.perspective_field(c, dtype=np.float32) for c in cameras]

    def torch32() -> object:
        return pf.perspective_field(batch)

    def torch32_backward() -> None:
        field = pf.perspective_field(graph)
        ok = field.valid
        (field.up[ok].sum() + field.latitude[ok].sum()).backward()

    loop64 = median_ms(numpy64, repeat=repeat)
    loop32 = median_ms(numpy32, repeat=repeat)
    one = median_ms(torch32, repeat=repeat)
    back = median_ms(torch32_backward, repeat=repeat)
    return [
        model,
        f"{loop64:.1f}",
        f"{loop32:.1f}",
        f"{one:.1f}",
        f"{back:.1f}",
        f"{loop32 / one:.2f}",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", default=["pinhole", "unified"])
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per median")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    rows = [_rows(model, args.repeat) for model in args.models]
    uptime = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout
    print(f"{machine()}, torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"uptime: {uptime.strip()}")
    print(f"{BATCH} cameras at {WIDTH}×{HEIGHT}, median ms of {args.repeat} runs\n")
    header = [
        "model",
        "NumPy loop float64",
        "NumPy loop float32",
        "torch batch float32",
        "torch batch float32 + backward",
        "NumPy float32 / torch",
    ]
    print(table(header, rows))


if __name__ == "__main__":
    main()
