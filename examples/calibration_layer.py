"""Calibration as a differentiable layer: a loss on cameras trains what predicts the fields.

A batch of 4 Brown–Conrady cameras (k1 < 0, mixed focal, roll and pitch) gives exact
fields; a "predictor" corrupts them with a learnable latitude bias per image (standing in
for a network's error, which starts at 2°). ``pft.calibrate`` fits the cameras
to the predicted fields in one batched Levenberg–Marquardt on torch and is differentiable
in the fields (the implicit derivative at the optimum), so a loss on the *cameras* (roll,
pitch and focal against the truth) trains the predictor through the layer: a few Adam
steps shrink the camera error. It writes ``calibration_layer.json`` (losses per step and
the camera errors before and after) into OUT_DIR.

Run: ``python examples/calibration_layer.py [OUT_DIR] [--steps 3]`` (needs torch; a few
seconds on one CPU core).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import torch

import pfields as pf
from pfields import torch as pft


def truth() -> list[pf.BrownConrady]:
    """Four lenses of 48×36 pixels."""
    return [
        pf.BrownConrady(48, 36, f, f, 24.0, 18.0, k1=k1, roll=r, pitch=p)
        for f, k1, r, p in [
            (40, -0.15, 0.05, 0.2),
            (55, -0.05, -0.1, -0.1),
            (35, -0.2, 0.0, 0.3),
            (45, -0.1, 0.15, -0.25),
        ]
    ]


def camera_error(camera: pf.Camera, cameras: list[pf.BrownConrady]) -> torch.Tensor:
    """Mean squared error of roll, pitch (radians) and log focal against the truth."""
    roll = torch.tensor([c.roll for c in cameras], dtype=torch.float64)
    pitch = torch.tensor([c.pitch for c in cameras], dtype=torch.float64)
    focal = torch.tensor([c.fx for c in cameras], dtype=torch.float64)
    c: object = camera
    parts = [c.roll - roll, c.pitch - pitch, torch.log(c.fx / focal)]  # type: ignore[attr-defined]
    return sum((part**2).mean() for part in parts)  # type: ignore[return-value]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="calibration_layer_out")
    parser.add_argument("--steps", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)
    cameras = truth()
    fields = [pf.perspective_field(c) for c in cameras]
    up = torch.tensor(np.stack([f.up for f in fields]))
    latitude = torch.tensor(np.stack([f.latitude for f in fields]))
    valid = torch.tensor(np.stack([f.valid for f in fields]))
    bias = torch.full((len(cameras), 1, 1), math.radians(2.0), dtype=torch.float64)
    bias.requires_grad_(True)
    optimiser = torch.optim.Adam([bias], lr=math.radians(0.4))
    start = pf.stack(cameras, like=latitude)  # the layer starts from the last fit
    losses = []
    for step in range(args.steps + 1):
        predicted = pf.PerspectiveField(up, latitude + bias, valid)
        fit = pft.calibrate(predicted, "brown_conrady", initial=start, max_pixels=512)
        loss = camera_error(fit.camera, cameras)
        losses.append(loss.item())
        print(f"step {step}: camera loss {loss.item():.3e}, converged {fit.converged.tolist()}")
        if step == args.steps:
            break
        optimiser.zero_grad()
        loss.backward()  # through the Levenberg–Marquardt layer into the predicted field
        optimiser.step()
    if not losses[-1] < losses[0]:
        raise SystemExit(f"the camera loss did not fall: {losses}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {"model": "brown_conrady", "batch": len(cameras), "losses": losses}
    (out / "calibration_layer.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out / 'calibration_layer.json'}")


if __name__ == "__main__":
    main()
