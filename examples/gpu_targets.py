"""Ground-truth fields of a batch of 64 random lens cameras, on the GPU, in a training step.

64 cameras of one distortion model (the Kannala–Brandt fisheye of ``cv2.fisheye`` by
default, its k1…k4 drawn per camera) are drawn with mixed focal length, roll, pitch and distortion
(``pf.sample_cameras``), stacked into one camera whose parameters are ``(64,)`` tensors on
the device (``pf.stack(cameras, like=tensor)``: a CUDA GPU when there is one, else the
CPU), and their exact Perspective Fields are computed there at once, on the model's one
implementation (``pf.perspective_field`` of the batch). Those fields are the targets of
the paper's loss (cross-entropy over the up and latitude bins,
``pft.perspective_loss(..., target=batch)``) in a few AdamW steps of a width-reduced
PerspectiveNet on views rendered from a synthetic panorama.

The check: the device targets equal the NumPy fields of the same cameras (printed, and
the script stops if they differ by more than 1e-4 rad in float32). It writes
``gpu_targets.json`` (device, model, timings, losses, the check) into OUT_DIR.

Run: ``python examples/gpu_targets.py [OUT_DIR] [--model kannala_brandt] [--size 32] [--steps 2]``
(needs torch; about ten seconds on one CPU core at the default size, which keeps
the example suite fast; ``--size 320`` is the paper's input).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import torch

import pfields as pf
from pfields import torch as pft

#: Cameras per batch.
BATCH = 64
#: Largest difference (radians) allowed between the device's float32 targets and the
#: NumPy float64 fields away from the zenith and nadir (|latitude| < 89°, where the up
#: vector's direction is well conditioned). Measured at the default size: at most 6.7e-6
#: for every samplable model (brown_conrady 5.6e-6; it was 1.7e-4 while the float32
#: undistortion stopped 64 ulps short of its target, docs/backends.md).
TOLERANCE = 1e-4


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default="gpu_targets_out", help="output folder")
    parser.add_argument("--model", default="kannala_brandt", help="a samplable camera model")
    parser.add_argument("--size", type=int, default=32, help="view side, a multiple of 32")
    parser.add_argument("--steps", type=int, default=2, help="training steps")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(0)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.type == "cpu":
        torch.set_num_threads(1)  # small tensors on a shared CPU: one thread is fastest
    rng = np.random.default_rng(0)
    size = args.size
    cameras = pf.sample_cameras(BATCH, rng, model=args.model, width=size, height=size)
    batch = pf.stack(cameras, like=torch.empty(0, dtype=torch.float32, device=device))

    # the targets: every camera's exact field, on the device, at once
    start = time.perf_counter()
    up, latitude = pft.field_targets(batch, device=device, dtype=torch.float32)
    if device.type == "cuda":
        torch.cuda.synchronize()
    target_ms = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    reference = [pf.perspective_field(c) for c in cameras]
    numpy_ms = (time.perf_counter() - start) * 1e3
    worst = 0.0
    for i, ref in enumerate(reference):
        ok = ref.valid & (np.abs(ref.latitude) < math.radians(89))
        if not np.array_equal(torch.isfinite(latitude[i]).cpu().numpy(), ref.valid):
            raise SystemExit(f"camera {i}: the device targets' validity differs from NumPy's")
        u, la = up[i].cpu().double().numpy(), latitude[i].cpu().double().numpy()
        worst = max(
            worst,
            float(np.abs(u[ok] - ref.up[ok]).max(initial=0.0)),
            float(np.abs(la[ok] - ref.latitude[ok]).max(initial=0.0)),
        )
    if worst > TOLERANCE:
        raise SystemExit(f"device targets differ from the NumPy fields by {worst:.2e} rad")

    # a training step: rendered views in, the paper's loss against the device targets
    panorama = pf.synthetic_panorama(512, 256, seed=0)
    images = np.stack(
        [
            pf.render(panorama, cam, yaw=float(rng.uniform(-math.pi, math.pi))).image
            for cam in cameras
        ]
    )
    x = torch.from_numpy(images[..., ::-1].astype(np.float32).transpose(0, 3, 1, 2).copy())
    x = x.to(device)  # BGR on 0-255, as the networks expect
    net = pft.PerspectiveNet.tiny(input_size=size).to(device)
    optimiser = torch.optim.AdamW(net.parameters(), lr=1e-3)
    losses = []
    for _ in range(args.steps):
        outputs = net(x)
        loss = pft.perspective_loss(outputs["up"], outputs["latitude"], batch)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(float(loss.detach()))
    if not all(math.isfinite(v) for v in losses):
        raise SystemExit(f"a loss is not finite: {losses}")

    report = {
        "device": str(device),
        "model": args.model,
        "cameras": BATCH,
        "size": size,
        "targets_ms": round(target_ms, 2),
        "numpy_loop_ms": round(numpy_ms, 2),
        "max_difference_rad": worst,
        "losses": losses,
    }
    temporary = out / f".gpu_targets.json.{os.getpid()}"
    temporary.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    temporary.replace(out / "gpu_targets.json")
    print(
        f"{BATCH} {args.model} cameras {size}×{size} on {device}: targets in {target_ms:.1f} ms "
        f"(NumPy loop {numpy_ms:.1f} ms), within {worst:.1e} rad of NumPy"
    )
    print("losses:", " ".join(f"{v:.3f}" for v in losses))


if __name__ == "__main__":
    main()
