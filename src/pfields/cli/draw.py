"""``pfields draw IMAGE FIELD``: a Perspective Field drawn over an image."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import (
    EXIT_STATUS,
    add_command,
    check_content,
    check_files,
    check_output_image,
    with_latitude_legend,
)

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields draw photo.jpg field.npz --out overlay.png
  pfields draw photo.jpg pred.pt --out overlay.png --spacing 40 --no-contours
  pfields draw photo.jpg fields/photo.npz --out overlay.jpg --no-legend   # the photo's size
"""


def register(subparsers: Any) -> None:
    """Add the ``draw`` sub-command."""
    parser = add_command(
        subparsers,
        "draw",
        help="draw a field over an image (arrows, latitude colours, contours, horizon)",
        description=(
            "Draw a Perspective Field over an image as in the paper's figures: green up "
            "arrows, the latitude as a colour overlay (red above the horizon, blue below), "
            "contours every 10° and the horizon thicker, with the latitude colour bar to the "
            "right (--no-legend: the image's size). FIELD is any field file pfields "
            "reads (a pfields file, a plain up/latitude .npz, the official network's output "
            "as .npz or .pt) of the image's size."
        ),
        examples=EXAMPLES,
    )
    parser.add_argument("image", metavar="IMAGE", help="image file (EXIF orientation applied)")
    parser.add_argument("field", metavar="FIELD", help="field file of the image's size")
    parser.add_argument("--out", required=True, metavar="IMAGE", help="the picture to write")
    parser.add_argument("--spacing", type=float, metavar="PX", help="pixels between arrows")
    parser.add_argument(
        "--alpha",
        type=float,
        default=0.5,
        help="opacity of the latitude colours in [0, 1] (default 0.5; 0: none)",
    )
    parser.add_argument("--no-contours", action="store_true", help="no latitude contours")
    parser.add_argument("--no-horizon", action="store_true", help="no thick horizon line")
    parser.add_argument(
        "--no-legend", action="store_true", help="no latitude colour bar (the image's size)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields draw``."""
    from ..errors import InvalidInputError
    from ..interop.files import load_any_field
    from ..io import read_image, write_image
    from ..viz import draw_field

    check_output_image(args.out)  # before the work
    check_files({"IMAGE": args.image, "FIELD": args.field}, {"--out": args.out})
    check_content(args.image, "image", "IMAGE")
    check_content(args.field, "field", "FIELD")
    image = read_image(args.image)
    field = load_any_field(args.field)
    if len(field.shape) != 2 or field.shape != image.shape[:2]:
        raise InvalidInputError(
            f"{args.field} is a field of shape {field.shape} but {args.image} is a "
            f"{image.shape[1]}×{image.shape[0]} image (shape {image.shape[:2]}); draw a field "
            "of the image's size"
        )
    options: dict[str, Any] = {"overlay_alpha": args.alpha, "horizon": not args.no_horizon}
    if args.spacing is not None:
        options["spacing"] = args.spacing
    if args.no_contours:
        options["contour_levels_deg"] = ()
    picture = draw_field(image, field, **options)
    if not args.no_legend:
        picture = with_latitude_legend(picture)
    print(f"wrote {write_image(args.out, picture)}")
    return EXIT_STATUS["ok"]
