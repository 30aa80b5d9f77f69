"""``pfields field``: the exact Perspective Field of a camera, as a field file and/or a picture."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ._common import (
    EXIT_STATUS,
    Stages,
    add_camera_options,
    add_command,
    check_files,
    check_output_image,
    describe_camera,
    field_output,
    with_latitude_legend,
)

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields field --size 640x480 --vfov-deg 60 --pitch-deg 10 --out field.npz --picture field.png
  pfields field --model unified --xi 0.9 --size 512x512 --vfov-deg 150 --picture fisheye.png
  pfields field --camera camera.json --out field.npz      # a pfields.dict_from_camera JSON
"""


def register(subparsers: Any) -> None:
    """Add the ``field`` sub-command."""
    parser = add_command(
        subparsers,
        "field",
        help="the exact field of a camera: a field file and/or a picture",
        description=(
            "Compute the exact Perspective Field (up vectors and latitude at every pixel) of "
            "a camera given by its parameters or a camera file; write it as a pfields field "
            "file (with the camera) and/or draw it. Prints the camera and the field's range."
        ),
        examples=EXAMPLES,
    )
    add_camera_options(parser, size_default="640x480")
    parser.add_argument("--out", metavar="FIELD.npz", help="write the field file here")
    parser.add_argument(
        "--picture",
        metavar="IMAGE",
        help="draw the field (on grey, with the latitude colour bar) into this image",
    )
    parser.add_argument(
        "--no-legend", action="store_true", help="no colour bar: the picture has the field's size"
    )
    parser.add_argument(
        "--dtype", choices=("float32", "float64"), default="float32", help="default float32"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields field``."""
    from ..fields import perspective_field
    from ..io import save_field
    from ._common import camera_from_options

    if args.picture is not None:
        check_output_image(args.picture)  # before the work
    out = field_output(args.out)
    check_files({}, {"--out": out, "--picture": args.picture})
    camera = camera_from_options(args)
    stage = Stages("field", camera.width * camera.height)
    with stage(f"computing the field ({camera.width}×{camera.height})"):
        field = perspective_field(camera, dtype=np.dtype(args.dtype))
    print(describe_camera(camera))
    valid = field.valid
    if valid.any():
        lat = np.degrees(field.latitude[valid])
        print(
            f"field {field.width}×{field.height} {field.dtype}: {100 * valid.mean():.1f}% valid, "
            f"latitude {lat.min():.2f}° to {lat.max():.2f}°"
        )
    else:
        print(f"field {field.width}×{field.height}: no valid pixel")
    picture = None
    if args.picture is not None:  # made before the first file is written
        from ..io import write_image
        from ..viz import draw_field  # needs OpenCV: a field file alone does not

        with stage("drawing the picture"):
            picture = draw_field(None, field)
            if not args.no_legend:
                picture = with_latitude_legend(picture)
    if out is not None:
        with stage(f"writing {out}"):
            path = save_field(out, field, camera=camera)
        print(f"wrote {path}")
    if picture is not None:
        with stage(f"writing {args.picture}"):
            path = write_image(args.picture, picture)
        print(f"wrote {path}")
    return EXIT_STATUS["ok"]
