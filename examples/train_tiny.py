"""Train a width-reduced PerspectiveNet on views of a synthetic panorama, on the CPU.

A few hundred steps of the paper's recipe in miniature: random cameras from the training
distribution (roll ±45°, pitch ±90°, vfov 30–120°), views rendered from a panorama, exact
fields as targets, the cross-entropy loss over the up and latitude bins, AdamW. It prints the
training loss and the APFD (paper Eq. 3, degrees) of held-out views as they fall. This shows
the pipeline works end to end; it makes no claim about the paper's accuracy.

Run: ``python examples/train_tiny.py [--steps 300]`` (about a minute on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import torch

import pfields as pf
from pfields import torch as pft


def evaluate(net: pft.PerspectiveNet, views: pft.PanoramaViews) -> float:
    """Mean APFD (degrees) of the network's arg-max fields over the views."""
    net.eval()
    batch = torch.stack([views[i]["image"] for i in range(len(views))])
    with torch.no_grad():
        out = net(batch)
    up, _ = pft.decode_up_logits(out["up"])
    lat, _ = pft.decode_latitude_logits(out["latitude"])
    scores = []
    for i in range(len(views)):
        _, truth, _ = views.sample(i)
        u = up[i].numpy().astype(np.float64)
        ok = np.linalg.norm(u, axis=-1) > 0
        u[~ok] = np.nan
        pred = pf.PerspectiveField(u, lat[i].numpy().astype(np.float64))
        scores.append(math.degrees(pf.apfd(pred, truth.astype(np.float64))))
    net.train()
    return float(np.mean(scores))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--size", type=int, default=64, help="view side, a multiple of 32")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)  # tiny tensors: one thread avoids oversubscription
    torch.manual_seed(0)

    panorama = pf.synthetic_panorama(1024, 512, seed=0)
    train = pft.PanoramaViews(
        [panorama], args.steps * args.batch, width=args.size, height=args.size, seed=1
    )
    held_out = pft.PanoramaViews([panorama], 16, width=args.size, height=args.size, seed=2)
    loader = torch.utils.data.DataLoader(train, batch_size=args.batch, shuffle=False)

    net = pft.PerspectiveNet.tiny("PersNet-360Cities", input_size=args.size)
    n_params = sum(p.numel() for p in net.parameters())
    print(f"tiny PerspectiveNet: {n_params:,} parameters, {args.size}×{args.size} views")
    opt = torch.optim.AdamW(net.parameters(), lr=2e-3, weight_decay=1e-2)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=2e-3, total_steps=args.steps)

    start = time.perf_counter()
    print(f"step {0:4d}  loss     —   held-out APFD {evaluate(net, held_out):6.2f}°")
    running = []
    for step, batch in enumerate(loader, start=1):
        out = net(batch["image"])
        loss = pft.perspective_loss(out["up"], out["latitude"], (batch["up"], batch["latitude"]))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        running.append(loss.item())
        if step % 50 == 0 or step == args.steps:
            apfd = evaluate(net, held_out)
            print(
                f"step {step:4d}  loss {np.mean(running[-50:]):6.3f}   "
                f"held-out APFD {apfd:6.2f}°   ({time.perf_counter() - start:5.1f} s)"
            )


if __name__ == "__main__":
    main()
