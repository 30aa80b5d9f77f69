"""``pfields reproject IMAGE``: undistort or straighten a photo of a known camera."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ._common import (
    EXIT_STATUS,
    Stages,
    add_camera_file_options,
    add_command,
    check_content,
    check_files,
    check_output_image,
    describe_camera,
    field_output,
    parse_size,
)

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields reproject fisheye.jpg --camera fisheye.json --to pinhole --vfov-deg 100 --out flat.png
  pfields reproject photo.jpg --camera photo_field.npz --to upright --out straight.png
  pfields reproject photo.jpg --camera lens.json --to pinhole --upright --out level.png --mask m.png
  pfields reproject flat.png --camera pinhole.json --to fisheye.json --out redistorted.png
  pfields reproject IMG_1.jpg --camera sparse/0/cameras.bin --camera-id 1 --to pinhole --out f.png
  pfields reproject photo.jpg --camera '1 OPENCV 1920 1080 1400 1400 960 540 -0.1 0.01 0 0' \
      --to pinhole --out flat.png
  pfields reproject photo.jpg --camera calibration.yml --to pinhole --out flat.png   # OpenCV
"""


def register(subparsers: Any) -> None:
    """Add the ``reproject`` sub-command."""
    parser = add_command(
        subparsers,
        "reproject",
        help="undistort or straighten an image of a known camera",
        description=(
            "Show an image as another camera with the same centre sees it: --to pinhole "
            "undistorts (by default with the source's focal lengths and principal point, "
            "as cv2.undistort), --to upright straightens (the same lens with roll and pitch "
            "0), --to FILE re-projects to any camera (a camera JSON or a field file's "
            "camera). Pixels the source does not see (outside its image, beyond its lens' "
            "fold) get --fill; --mask writes them as 0 (seen: 255)."
        ),
        examples=EXAMPLES,
    )
    parser.add_argument("image", metavar="IMAGE", help="the photo (any format pf.read_image reads)")
    add_camera_file_options(parser, required=True)
    parser.add_argument(
        "--to",
        required=True,
        metavar="pinhole|upright|FILE",
        help="the output's camera: 'pinhole' (undistorted), 'upright' (roll and pitch 0) or "
        "a camera in any form --camera takes",
    )
    parser.add_argument(
        "--to-camera-id",
        type=int,
        metavar="ID",
        help="which camera of a COLMAP cameras.txt/cameras.bin given to --to",
    )
    parser.add_argument("--out", required=True, metavar="IMAGE", help="the output image")
    parser.add_argument(
        "--upright",
        action="store_true",
        help="also set the output camera's roll and pitch to 0 (with --to pinhole or a file)",
    )
    parser.add_argument(
        "--vfov-deg",
        type=float,
        metavar="DEG",
        help="--to pinhole: vertical field of view (default: the source's focal lengths)",
    )
    parser.add_argument(
        "--size",
        type=parse_size,
        metavar="WxH",
        help="--to pinhole: output size (default: the image's)",
    )
    parser.add_argument(
        "--interpolation",
        choices=("nearest", "linear", "cubic"),
        default="linear",
        help="resampling kernel (default: linear)",
    )
    parser.add_argument(
        "--fill",
        type=float,
        metavar="VALUE",
        help="value of pixels the source does not see (default 0; NaN in float images)",
    )
    parser.add_argument(
        "--mask", metavar="IMAGE", help="also write the seen pixels (255) as an image"
    )
    parser.add_argument("--field", metavar="FIELD.npz", help="also write the output's exact field")
    parser.set_defaults(func=run)


def target_camera(args: argparse.Namespace, source: Any) -> Any:
    """The output camera the options describe, for the photo's camera ``source``.

    ``--to`` is a keyword (the pinhole model's name, or ``upright``) before a file name.
    """
    from ..cameras import Pinhole
    from ..errors import InvalidInputError
    from ..panorama import undistorted, upright
    from ._cameras import read_camera

    pinhole_only = {"--vfov-deg": args.vfov_deg, "--size": args.size}
    keyword = args.to in (Pinhole.model, "upright")
    if keyword and args.to_camera_id is not None:
        raise InvalidInputError("--to-camera-id chooses a camera of a --to FILE")
    if args.to != Pinhole.model:
        given = [name for name, value in pinhole_only.items() if value is not None]
        if given:
            raise InvalidInputError(f"{', '.join(given)} only go with --to pinhole")
    if args.to == "upright":
        if args.upright:
            raise InvalidInputError("--upright repeats --to upright; give one of them")
        return upright(source)
    if args.to == Pinhole.model:
        vfov = None
        if args.vfov_deg is not None:
            if not (math.isfinite(args.vfov_deg) and 0 < args.vfov_deg < 180):
                raise InvalidInputError(f"--vfov-deg must lie in (0, 180); got {args.vfov_deg}")
            vfov = math.radians(args.vfov_deg)
        width, height = args.size or (None, None)
        target: Any = undistorted(source, vfov=vfov, width=width, height=height)
    else:
        target = read_camera(args.to, args.to_camera_id)
    return upright(target) if args.upright else target


def run(args: argparse.Namespace) -> int:
    """Run ``pfields reproject``."""
    import numpy as np

    from ..errors import InvalidInputError
    from ..fields import perspective_field
    from ..io import read_image, save_field, write_image
    from ..io.images import check_image_suffix
    from ..panorama import reproject_maps
    from ._cameras import read_camera

    for path in (args.out, args.mask):
        if path is not None:
            check_image_suffix(path)  # before the work
    field_path = field_output(args.field)
    check_files(
        {"IMAGE": args.image, "CAMERA": args.camera},
        {"--out": args.out, "--mask": args.mask, "--field": field_path},
    )
    check_content(args.image, "image", "IMAGE")
    if args.mask is not None:
        check_output_image(args.mask, "uint8", 1)
    source = read_camera(args.camera, args.camera_id)
    target = target_camera(args, source)
    image = read_image(args.image)
    check_output_image(args.out, image.dtype, 1 if image.ndim == 2 else image.shape[2])
    h, w = image.shape[:2]
    if (w, h) != (source.width, source.height):
        raise InvalidInputError(
            f"{args.image} is {w}×{h} but the camera of {args.camera} is "
            f"{source.width}×{source.height}; give the camera of this image (pf.transforms "
            "resizes cameras)"
        )
    stage = Stages("reproject", max(w * h, target.width * target.height))
    with stage(f"building the maps ({target.width}×{target.height})"):
        maps = reproject_maps(source, target)
    with stage("resampling the image"):
        view = maps.apply(image, interpolation=args.interpolation, fill=args.fill)
    # every output is made before the first is written
    mask = np.where(view.valid, np.uint8(255), np.uint8(0)) if args.mask is not None else None
    field = None
    if field_path is not None:
        with stage("computing the field"):
            field = perspective_field(target)
    print(f"{args.image} ({w}×{h}): {describe_camera(source)}")
    print(f"→ {describe_camera(target)}")
    print(f"{100 * view.valid.mean():.1f}% of the output seen by the source")
    with stage(f"writing {args.out}"):
        path = write_image(args.out, view.image)
    print(f"wrote {path}")
    if mask is not None:
        print(f"wrote {write_image(args.mask, mask)}")
    if field is not None and field_path is not None:
        meta = {"reprojected_from": str(args.image)}
        with stage(f"writing {field_path}"):
            path = save_field(field_path, field, camera=target, metadata=meta)
        print(f"wrote {path}")
    return EXIT_STATUS["ok"]
