"""``pfields render PANORAMA``: one view of an equirectangular panorama, with its exact field."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ._common import (
    EXIT_STATUS,
    Stages,
    add_camera_options,
    add_command,
    check_content,
    check_files,
    check_output_image,
    describe_camera,
    field_output,
)

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields render pano.jpg --out view.png --size 640x480 --vfov-deg 70 --yaw-deg 30 --pitch-deg 10
  pfields render pano.jpg --out fisheye.png --model unified --xi 0.9 --vfov-deg 160
  pfields render pano.exr --out view.exr --camera camera.json --field view.npz
"""


def register(subparsers: Any) -> None:
    """Add the ``render`` sub-command."""
    parser = add_command(
        subparsers,
        "render",
        help="one view of an equirectangular panorama (and its exact field)",
        description=(
            "Render what a camera sees of a 360°×180° equirectangular panorama (column 0 at "
            "longitude −180°, row 0 at the zenith): any registered camera model, looking at "
            "--yaw-deg (> 0 turns right), with its roll and pitch. Like py360convert's e2p, "
            "in pfields' conventions; --field also writes the view's exact Perspective Field."
        ),
        examples=EXAMPLES,
    )
    parser.add_argument("panorama", metavar="PANORAMA", help="equirectangular image file")
    parser.add_argument("--out", required=True, metavar="IMAGE", help="the view (format by suffix)")
    parser.add_argument(
        "--yaw-deg", type=float, default=0.0, metavar="DEG", help="longitude of the optical axis"
    )
    add_camera_options(parser, size_default="640x480")
    parser.add_argument("--field", metavar="FIELD.npz", help="also write the view's exact field")
    parser.add_argument(
        "--interpolation",
        choices=("nearest", "linear", "cubic"),
        default="linear",
        help="resampling kernel (default: linear)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields render``."""
    from ..errors import InvalidInputError
    from ..fields import perspective_field
    from ..io import read_image, save_field, write_image
    from ..io.images import check_image_suffix
    from ..panorama import render
    from ._common import camera_from_options

    if not math.isfinite(args.yaw_deg):
        raise InvalidInputError(f"--yaw-deg must be finite; got {args.yaw_deg}")
    check_image_suffix(args.out)  # before the work
    field_path = field_output(args.field)
    check_files({"PANORAMA": args.panorama}, {"--out": args.out, "--field": field_path})
    check_content(args.panorama, "image", "PANORAMA")
    camera = camera_from_options(args)
    panorama = read_image(args.panorama)
    check_output_image(args.out, panorama.dtype, 1 if panorama.ndim == 2 else panorama.shape[2])
    h, w = panorama.shape[:2]
    yaw = math.radians(args.yaw_deg)
    stage = Stages("render", camera.width * camera.height)
    with stage(f"rendering the view ({camera.width}×{camera.height})"):
        view = render(panorama, camera, yaw=yaw, interpolation=args.interpolation)
    field = None
    if field_path is not None:  # all work before the first write
        with stage("computing the field"):
            field = perspective_field(camera)
    print(f"{args.panorama} ({w}×{h}) at yaw {args.yaw_deg:g}° → {describe_camera(camera)}")
    with stage(f"writing {args.out}"):
        path = write_image(args.out, view.image)
    print(f"wrote {path}")
    if field is not None and field_path is not None:
        meta = {"panorama": str(args.panorama), "yaw": yaw}
        with stage(f"writing {field_path}"):
            path = save_field(field_path, field, camera=camera, metadata=meta)
        print(f"wrote {path}")
    return EXIT_STATUS["ok"]
