"""What the commands share: exit statuses, help layout, sizes, camera options, progress."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

import numpy as np

__all__ = [
    "EXIT_HELP",
    "EXIT_STATUS",
    "LONG_WORK_PIXELS",
    "Progress",
    "Stages",
    "add_camera_file_options",
    "add_camera_options",
    "add_command",
    "camera_from_options",
    "check_output_image",
    "describe_camera",
    "parse_size",
    "with_latitude_legend",
]

#: The exit statuses of every command.
EXIT_STATUS: dict[str, int] = {
    "ok": 0,
    "some failed": 1,
    "usage": 2,
    "internal": 3,
    "interrupted": 130,
    "broken pipe": 141,
    "terminated": 143,
}

#: The most pixels a ``--size`` may ask for: what ``pf.read_image`` and ``pf.load_field``
#: read by default, so that every image and field a command writes can be read back.
MAX_PIXELS = 1 << 28

EXIT_HELP = """\
exit status:
  0    success
  1    the work ran, but some of it failed (each failure named on stderr)
  2    bad arguments or input: unreadable or malformed files, values out of range,
       files that cannot be written, not enough memory
  3    internal error (a bug: please report it; PFIELDS_DEBUG=1 shows the traceback)
  130  interrupted (Ctrl-C)
  141  output closed early (e.g. '| head'), like a command killed by SIGPIPE
  143  stopped by SIGTERM (dataset, evaluate: finished work is kept)"""


def add_command(
    subparsers: Any, name: str, *, help: str, description: str, examples: str
) -> argparse.ArgumentParser:
    """A sub-command parser whose ``--help`` ends with examples and the exit statuses."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name,
        help=help,
        description=description,
        epilog=f"examples:\n{examples.rstrip()}\n\n{EXIT_HELP}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return parser


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``WIDTHxHEIGHT`` (e.g. ``320x240``) for ``--size`` options."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as error:
        raise argparse.ArgumentTypeError(
            f"size must be WIDTHxHEIGHT, e.g. 320x240; got {text!r}"
        ) from error
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"size must be positive; got {text!r}")
    if w * h > MAX_PIXELS:
        raise argparse.ArgumentTypeError(
            f"size must be at most {MAX_PIXELS} pixels (2**28, the most pfields reads back); "
            f"got {text} = {w * h} pixels"
        )
    return w, h


# -- a camera from options ---------------------------------------------------------------------


def _own_parameters() -> dict[str, list[str]]:
    """Each own parameter of the registered models → the models that declare it."""
    from ..cameras import MODELS, IntrinsicCamera

    names: dict[str, list[str]] = {}
    for model, cls in MODELS.items():
        if isinstance(cls, type) and issubclass(cls, IntrinsicCamera):
            for p in cls.parameters:
                names.setdefault(p.name, []).append(model)
    return names


def add_camera_file_options(group: Any, *, required: bool = False, help_suffix: str = "") -> None:
    """``--camera FILE|LINE`` in any form ``pfields.cli._cameras`` reads, and ``--camera-id``."""
    from ._cameras import CAMERA_HELP

    group.add_argument(
        "--camera", required=required, metavar="FILE|LINE", help=CAMERA_HELP + help_suffix
    )
    group.add_argument(
        "--camera-id",
        type=int,
        metavar="ID",
        help="which camera of a COLMAP cameras.txt/cameras.bin holding several",
    )


def add_camera_options(parser: argparse.ArgumentParser, *, size_default: str | None) -> None:
    """``--camera FILE`` or the model, size, angles and parameters of a camera."""
    from ..cameras import MODELS, IntrinsicCamera, Pinhole

    models = [
        m for m, c in MODELS.items() if isinstance(c, type) and issubclass(c, IntrinsicCamera)
    ]
    group = parser.add_argument_group(
        "camera", "a camera file, or a model with its size, field of view and angles (degrees)"
    )
    add_camera_file_options(group, help_suffix="; replaces the options below")
    group.add_argument(
        "--model", choices=models, default=Pinhole.model, help="camera model (default: pinhole)"
    )
    size_help = "image size WIDTHxHEIGHT"
    group.add_argument(
        "--size",
        type=parse_size,
        default=None if size_default is None else parse_size(size_default),
        metavar="WxH",
        help=size_help + (f" (default: {size_default})" if size_default else ""),
    )
    group.add_argument(
        "--vfov-deg",
        type=float,
        default=60.0,
        metavar="DEG",
        help="vertical field of view through the principal point (default: 60)",
    )
    group.add_argument("--roll-deg", type=float, default=0.0, metavar="DEG", help="default 0")
    group.add_argument(
        "--pitch-deg", type=float, default=0.0, metavar="DEG", help="> 0 looks up (default 0)"
    )
    group.add_argument("--cx", type=float, metavar="PX", help="principal point x (default W/2)")
    group.add_argument("--cy", type=float, metavar="PX", help="principal point y (default H/2)")
    for name, owners in sorted(_own_parameters().items()):
        group.add_argument(
            f"--{name}", type=float, metavar="VALUE", help=f"{', '.join(owners)} parameter"
        )


def camera_from_options(args: argparse.Namespace, size: tuple[int, int] | None = None) -> Any:
    """The camera the options describe; ``size`` fills in when ``--size`` was not given."""
    from ..cameras import model_class
    from ..errors import InvalidInputError
    from ._cameras import read_camera

    if args.camera is not None:
        return read_camera(args.camera, args.camera_id)
    if args.camera_id is not None:
        raise InvalidInputError("--camera-id chooses a camera of --camera FILE; give --camera")
    cls: Any = model_class(args.model)
    width, height = args.size or size or (None, None)
    if width is None or height is None:
        raise InvalidInputError("give --size WxH (or --camera FILE)")
    own = {p.name for p in cls.parameters}
    values = {}
    for name in _own_parameters():
        value = getattr(args, name)
        if value is not None and name not in own:
            raise InvalidInputError(f"--{name} is not a parameter of the {args.model} model")
        if value is not None:
            values[name] = value
    for name in ("vfov_deg", "roll_deg", "pitch_deg"):
        if not math.isfinite(getattr(args, name)):
            raise InvalidInputError(f"--{name.replace('_', '-')} must be finite")
    return cls.from_degrees(
        width,
        height,
        vfov_deg=args.vfov_deg,
        roll_deg=args.roll_deg,
        pitch_deg=args.pitch_deg,
        cx=args.cx,
        cy=args.cy,
        **values,
    )


def describe_camera(camera: Any) -> str:
    """One line for people: model, size, angles in degrees, focal and principal point."""
    from ..cameras import IntrinsicCamera, centered_vfov

    if not isinstance(camera, IntrinsicCamera):
        return f"{camera.model} {camera.width}×{camera.height}"
    own = "".join(f", {p.name} {getattr(camera, p.name):.6g}" for p in camera.parameters)
    return (
        f"{camera.model} {camera.width}×{camera.height}: roll {math.degrees(camera.roll):.6g}°, "
        f"pitch {math.degrees(camera.pitch):.6g}°, vfov {math.degrees(centered_vfov(camera)):.6g}°"
        f"{own}; fx {camera.fx:.6g}, fy {camera.fy:.6g}, cx {camera.cx:.6g}, cy {camera.cy:.6g} px"
    )


def check_files(inputs: dict[str, str | None], outputs: dict[str, str | None]) -> None:
    """Refuse, before any work, outputs that cannot be written or would overwrite an input.

    Parameters
    ----------
    inputs, outputs : dict
        Option or argument name (``"IMAGE"``, ``"--out"``) → path (``None``: not given).
        Field outputs are given as ``save_field`` writes them (with ``.npz``).

    Raises
    ------
    InvalidInputError
        An output that is a folder, in a folder that does not exist, or the same file as
        an input or another output (``pfields reproject --out X X``).
    """
    from ..errors import InvalidInputError

    seen: dict[tuple[Any, ...], str] = {}
    for name, value in inputs.items():
        if value is not None:
            seen.setdefault(_identity(Path(value)), f"{name} {value}")
    for name, value in outputs.items():
        if value is None:
            continue
        path = Path(value)
        if path.is_dir():
            raise InvalidInputError(f"{name} {value} is a folder; give the file to write")
        folder = path.parent
        if not folder.is_dir():
            raise InvalidInputError(
                f"{name} {value}: the folder {folder} does not exist (nothing was written)"
            )
        same = seen.get(_identity(path))
        if same is not None:
            raise InvalidInputError(
                f"{name} {value} is the same file as {same}; pfields never writes over its "
                "input or another output: give another file"
            )
        seen[_identity(path)] = f"{name} {value}"


def _identity(path: Path) -> tuple[Any, ...]:
    """A file's identity: its device and inode when it exists, else its resolved path."""
    try:
        info = path.stat()
    except OSError:
        return ("path", os.path.realpath(path))
    return ("inode", info.st_dev, info.st_ino)


def check_content(path: str, expected: str, what: str) -> None:
    """Refuse an input whose content is the other kind (an image given as a field file).

    ``expected`` is ``"image"`` or ``"field"``; a file of neither kind is left to its
    reader (which says why it cannot read it).

    Raises
    ------
    FileFormatError
        When the first bytes show the other kind.
    """
    from ..errors import FileFormatError
    from ..io.images import content_kind

    kind = content_kind(path)
    if kind is None or kind == expected:
        return
    holds = "a field file (a zip archive or pickle)" if kind == "field" else "an image"
    raise FileFormatError(f"{what} {path} holds {holds}, not {_ARTICLE[expected]}")


_ARTICLE = {"image": "an image", "field": "a field file"}


def field_output(path: str | None) -> str | None:
    """The path ``save_field`` writes for ``path`` (``.npz`` appended when missing)."""
    if path is None or Path(path).suffix.lower() == ".npz":
        return path
    return path + ".npz"


def check_output_image(path: str, dtype: Any = "uint8", channels: int = 3) -> None:
    """Refuse, before any work, an output image whose format cannot hold what will be written.

    Pictures are ``uint8`` RGB; a rendered view has its panorama's type and channels.
    """
    from ..errors import FileFormatError
    from ..io.images import WRITE_FORMATS, check_image_suffix

    suffix = check_image_suffix(path)
    name = np.dtype(dtype).name
    types, counts = WRITE_FORMATS[suffix]
    if name not in types or channels not in counts:
        holders = [s for s, (t, c) in WRITE_FORMATS.items() if name in t and channels in c]
        raise FileFormatError(
            f"{path}: a {suffix} image holds {' or '.join(types)} with "
            f"{', '.join(map(str, counts))} channel(s); this one would be {name} with "
            f"{channels}: use {', '.join(holders) or 'another format'}"
        )


# -- pictures -----------------------------------------------------------------------------------

#: The shortest latitude legend drawn beside a picture (a smaller picture gets white above
#: and below it).
LEGEND_MIN_HEIGHT = 60


def with_latitude_legend(picture: Any) -> Any:
    """``picture`` with the latitude colour bar of ``pf.viz.draw_field`` to its right."""
    from ..viz import latitude_legend, with_legend

    return with_legend(picture, latitude_legend(max(picture.shape[0], LEGEND_MIN_HEIGHT)))


# -- progress -----------------------------------------------------------------------------------


class Progress:
    """``[12/300] 4.1 files/s`` redrawn on a terminal's stderr; silent elsewhere or when off."""

    def __init__(self, total: int, unit: str, *, enabled: bool, stream: TextIO | None = None):
        self.stream = stream or sys.stderr
        self.total, self.unit, self.done = total, unit, 0
        self.enabled = enabled and total > 1 and self.stream.isatty()
        self.start = time.perf_counter()
        self.shown = False

    def clear(self) -> None:
        """Erase the line (before printing a result to the same terminal)."""
        if self.shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self.shown = False

    def advance(self) -> None:
        """Count one item and redraw."""
        self.done += 1
        if not self.enabled:
            return
        rate = self.done / max(time.perf_counter() - self.start, 1e-9)
        self.stream.write(f"\r\033[K[{self.done}/{self.total}] {rate:.1f} {self.unit}/s")
        self.stream.flush()
        self.shown = True


#: Work on at least this many pixels (2048 × 2048) prints a line on stderr per stage: a
#: 16384 × 16384 field or reprojection takes more than 15 s.
LONG_WORK_PIXELS = 1 << 22


class Stages:
    """Progress of one command's long work: a line on stderr as each stage starts and ends.

    ``pfields field: computing the field (16384×16384) …`` then ``pfields field: computing
    the field: 12.3 s``. Written for work of at least ``LONG_WORK_PIXELS`` pixels (to a
    terminal or a log alike: a line each, no redrawing); silent for smaller work.
    """

    def __init__(self, command: str, pixels: int, stream: TextIO | None = None):
        self.command = command
        self.stream = stream or sys.stderr
        self.enabled = pixels >= LONG_WORK_PIXELS

    @contextlib.contextmanager
    def __call__(self, what: str) -> Iterator[None]:
        """A stage: its line before, its duration after (nothing when it fails)."""
        if not self.enabled:
            yield
            return
        self.stream.write(f"pfields {self.command}: {what} …\n")
        self.stream.flush()
        start = time.perf_counter()
        yield
        elapsed = time.perf_counter() - start
        self.stream.write(f"pfields {self.command}: {what}: {elapsed:.1f} s\n")
        self.stream.flush()
