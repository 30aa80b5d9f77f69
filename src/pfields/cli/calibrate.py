"""``pfields calibrate FILE...``: cameras from field files, or images through a network.

The engine is ``pfields.batch``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from typing import Any

from ..calibration import DEFAULT_LOSS, calibratable_models
from ..cameras import Pinhole
from ..io.images import READ_FORMATS
from ._cameras import CAMERA_FORMATS
from ._common import EXIT_STATUS, Progress, add_command

#: The standard deviation of the focal prior from EXIF, relative to its focal length: the
#: 35 mm equivalent is rounded to a millimetre and defined across the diagonal, and lenses
#: breathe with focus.
EXIF_PRIOR_SIGMA = 0.1

#: Suffixes of the image files ``--checkpoint`` takes from a folder (and tells apart without).
IMAGE_SUFFIXES: tuple[str, ...] = tuple(s for group in READ_FORMATS.values() for s in group)

__all__ = ["register", "run"]

EXAMPLES = """\
  pfields calibrate field.npz                      # one file: values with standard errors
  pfields calibrate out/fields/                    # every field file of a folder: a table
  pfields calibrate 'out/fields/*.npz' --workers 0 --csv > cameras.csv
  pfields calibrate pred.pt --model unified --json | head -n 3   # JSON Lines
  pfields calibrate photo.jpg --checkpoint paramnet_gsv_rpf.pth   # an image, via the network
  pfields calibrate photos/ --checkpoint cvpr2023.pth --fields-dir fields/ --csv > cameras.csv
  pfields calibrate field.npz --model brown_conrady --estimate k1,k2,p1,p2 --prior vfov_deg=70:10
  pfields calibrate fields/ --model kannala_brandt --camera-format colmap > cameras.txt
  pfields calibrate field.npz --model brown_conrady --camera-out calibration.yml   # OpenCV
"""


def register(subparsers: Any) -> None:
    """Add the ``calibrate`` sub-command to the ``pfields`` parser."""
    parser = add_command(
        subparsers,
        "calibrate",
        help="estimate camera parameters from field files (or images, with --checkpoint)",
        description=(
            "Fit a camera (roll, pitch, field of view, principal point and the model's own "
            "parameters) to Perspective Fields: pfields field files, plain .npz files with "
            "up/latitude (radians), the official network's output (pred_gravity_original, "
            "pred_latitude_original in degrees) as .npz or torch .pt. FILE may be a folder "
            "(its .npz/.pt/.pth files) or a quoted glob pattern. With --checkpoint, FILE "
            "are images (a folder gives its image files): a PerspectiveNet predicts each "
            "one's field, which is then fitted (pfields.torch.calibrate_image; needs "
            "PyTorch). One file prints its values with standard errors; several print a "
            "table, one row per file as each is done. Files that cannot be read are skipped "
            "and named on stderr."
        ),
        examples=EXAMPLES,
    )
    parser.add_argument("files", nargs="+", metavar="FILE", help="field files, folders, globs")
    parser.add_argument(
        "--model",
        choices=calibratable_models(),
        default=Pinhole.model,
        help=f"camera model to fit (default: {Pinhole.model})",
    )
    parser.add_argument(
        "--fixed-principal-point",
        action="store_true",
        help="hold the principal point at the image centre (the centred variant)",
    )
    parser.add_argument(
        "--separate-focals", action="store_true", help="estimate fx and fy separately"
    )
    parser.add_argument(
        "--estimate",
        metavar="NAMES",
        type=_names,
        help="the model's own parameters to fit, comma-separated (e.g. k1,k2,p1,p2; default: "
        "those 'pfields models MODEL' marks fitted; '' for none)",
    )
    parser.add_argument(
        "--prior",
        action="append",
        type=_prior,
        default=[],
        metavar="NAME=MEAN:SIGMA",
        help="a Gaussian prior on a fitted parameter (repeatable): roll_deg, pitch_deg, "
        "vfov_deg (degrees), focal, cx, cy (pixels) or an own parameter (k1, xi, ...)",
    )
    parser.add_argument(
        "--loss",
        choices=("huber", "linear", "soft_l1", "cauchy", "arctan"),
        default=DEFAULT_LOSS,
        help=f"robust loss (default: {DEFAULT_LOSS})",
    )
    parser.add_argument(
        "--whiten",
        action="store_true",
        help="refit by generalised least squares, the residuals whitened by their estimated "
        "spatial correlation (calibrate(..., whiten=True); for predicted fields)",
    )
    parser.add_argument(
        "--max-pixels",
        type=int,
        default=None,
        help="number of pixels on the residual grid (default 4096; 0 = every pixel)",
    )
    out = parser.add_mutually_exclusive_group()
    out.add_argument(
        "--json", action="store_true", help="JSON Lines: one object per file, one per line"
    )
    out.add_argument("--csv", action="store_true", help="CSV: a header, then one row per file")
    out.add_argument(
        "--camera-format",
        choices=CAMERA_FORMATS,
        help="print the fitted cameras instead of the report: json (pfields camera JSON "
        "Lines), colmap (cameras.txt, ids 1, 2, ... in file order), opencv (FileStorage "
        "YAML; one file)",
    )
    parser.add_argument(
        "--camera-out",
        metavar="FILE",
        help="also write the fitted camera(s) to FILE: cameras.txt/.bin (COLMAP, every file's "
        "camera), .yml/.yaml (OpenCV) or .json (pfields; OpenCV's with --camera-format "
        "opencv); one camera unless COLMAP",
    )
    parser.add_argument(
        "--workers", type=int, default=1, metavar="N", help="processes (default 1; 0: every core)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    images = parser.add_argument_group(
        "images", "calibrate images through a PerspectiveNet (needs PyTorch; no download)"
    )
    images.add_argument(
        "--checkpoint",
        metavar="FILE",
        help="a local checkpoint: an official one (cvpr2023.pth, paramnet_gsv_rpf.pth, ...) "
        "or one PerspectiveNet.save_checkpoint wrote; FILE are then images",
    )
    images.add_argument(
        "--net-version",
        metavar="NAME",
        help="the checkpoint's version when its file name is not a released one "
        "(e.g. PersNet_Paramnet-GSV-centered)",
    )
    images.add_argument(
        "--no-exif-prior",
        action="store_true",
        help="do not use the focal length in each image's EXIF (by default it is a focal "
        f"prior with a {100 * EXIF_PRIOR_SIGMA:g}%% standard deviation, said on stderr; a "
        "--prior on focal or vfov_deg replaces it)",
    )
    images.add_argument(
        "--sensor-width-mm",
        type=float,
        metavar="MM",
        help="the sensor's long side, for EXIF that has FocalLength but no 35 mm equivalent "
        "nor focal-plane resolution",
    )
    images.add_argument(
        "--fields-dir",
        metavar="DIR",
        help="also write each image's predicted field to DIR/NAME.npz (with the fitted camera)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``pfields calibrate``; 0 all fitted, 1 some failed, 2 nothing could be read."""
    from ..batch import calibrate_files, expand_paths
    from ..calibration import DEFAULT_MAX_PIXELS
    from ..cameras import camera_from_dict
    from ..errors import InvalidInputError

    if args.workers < 0:
        raise InvalidInputError(f"--workers must be ≥ 0; got {args.workers}")
    if args.max_pixels is not None and args.max_pixels < 0:
        raise InvalidInputError(f"--max-pixels must be ≥ 0; got {args.max_pixels}")
    max_pixels = args.max_pixels
    if max_pixels is None:
        max_pixels = DEFAULT_MAX_PIXELS
    elif max_pixels == 0:
        max_pixels = None
    options: dict[str, Any] = {
        "model": args.model,
        "estimate_principal_point": not args.fixed_principal_point,
        "separate_focals": args.separate_focals,
        "loss": args.loss,
        "max_pixels": max_pixels,
    }
    if args.whiten:
        options["whiten"] = True
    if args.estimate is not None:
        options["estimate"] = args.estimate
    if args.prior:
        options["priors"] = dict(args.prior)
    if args.camera_format == "opencv" and args.camera_out is None and len(args.files) != 1:
        raise InvalidInputError("--camera-format opencv prints one camera: give one file")
    if args.checkpoint is None:
        for flag in ("net_version", "fields_dir", "sensor_width_mm"):
            if getattr(args, flag) is not None:
                raise InvalidInputError(f"--{flag.replace('_', '-')} needs --checkpoint FILE")
        paths, problems = expand_paths(args.files)
        paths = _without_images(paths, problems)
        results = calibrate_files(paths, workers=args.workers, **options)
    else:
        if args.workers != 1:
            raise InvalidInputError(
                "--workers: images are calibrated in this process (the network uses every "
                f"core); got --workers {args.workers}"
            )
        paths, problems = expand_paths(args.files, IMAGE_SUFFIXES)
        paths = _only_images(paths, problems)
        results = _image_results(paths, args, options) if paths else iter(())
    for item, reason in problems.items():
        print(f"pfields calibrate: error: {item}: {reason}", file=sys.stderr)
    columns = _columns(args)
    single = len(paths) == 1 and not problems
    writer = _writer(args, columns, single)
    progress = Progress(
        len(paths), "images" if args.checkpoint else "files", enabled=not args.quiet
    )
    read = failed = 0
    cameras: list[tuple[str, Any]] = []
    for result in results:
        progress.clear()
        if result.report is None:
            print(f"pfields calibrate: error: {result.path}: {result.error}", file=sys.stderr)
        else:
            read += 1
        failed += not result.ok
        if result.ok and result.report is not None:
            cameras.append((str(result.path), camera_from_dict(result.report["camera"])))
        elif result.report is not None and args.camera_format is not None:
            print(f"pfields calibrate: error: {result.path}: fit failed", file=sys.stderr)
        if args.camera_format is None:
            writer(result)
        sys.stdout.flush()
        progress.advance()
    progress.clear()
    if read == 0:
        return EXIT_STATUS["usage"]
    _write_cameras(args, cameras)
    return EXIT_STATUS["some failed"] if failed or problems else EXIT_STATUS["ok"]


def _names(text: str) -> tuple[str, ...]:
    """``--estimate k1,k2``: the names (empty: none)."""
    return tuple(n.strip() for n in text.split(",") if n.strip())


#: The --prior names in degrees, and the radians calibrate's priors take.
_DEGREE_PRIORS = {"roll_deg": "roll", "pitch_deg": "pitch", "vfov_deg": "vfov"}


def _prior(text: str) -> tuple[str, tuple[float, float]]:
    """``NAME=MEAN:SIGMA`` → ``(name, (mean, sigma))`` in calibrate's units (radians)."""
    try:
        name, rest = text.split("=", 1)
        mean, sigma = (float(v) for v in rest.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a prior is NAME=MEAN:SIGMA (e.g. vfov_deg=60:5 or k1=-0.1:0.05); got {text!r}"
        ) from None
    name = name.strip()
    if not (math.isfinite(mean) and math.isfinite(sigma) and sigma > 0):
        raise argparse.ArgumentTypeError(f"{name}: MEAN must be finite and SIGMA > 0; got {text!r}")
    if name in ("roll", "pitch", "vfov"):
        raise argparse.ArgumentTypeError(f"give {name}_deg=MEAN:SIGMA in degrees; got {text!r}")
    if name in _DEGREE_PRIORS:
        return _DEGREE_PRIORS[name], (math.radians(mean), math.radians(sigma))
    return name, (mean, sigma)


def _write_cameras(args: argparse.Namespace, cameras: list[tuple[str, Any]]) -> None:
    """Print the cameras in ``--camera-format`` and write ``--camera-out``."""
    from ._cameras import camera_format_of, camera_text, write_cameras

    if args.camera_format is not None and args.camera_out is None and cameras:
        sys.stdout.write(camera_text(cameras, args.camera_format))
    if args.camera_out is not None:
        if not cameras:
            print("pfields calibrate: no camera fitted: nothing written", file=sys.stderr)
            return
        form = camera_format_of(args.camera_out, args.camera_format)
        path = write_cameras(args.camera_out, cameras, form)
        print(f"wrote {path}", file=sys.stderr)


def _without_images(paths: list[Any], problems: dict[str, str]) -> list[Any]:
    """The paths without image files, which are named in ``problems`` with the remedy.

    A file is judged by its content (its first bytes), its suffix only when the content
    is neither an image nor a field file; a suffix that contradicts the content is named.
    """
    from ..io.images import content_kind

    kept = []
    for path in paths:
        kind = content_kind(path)
        named_image = path.suffix.lower() in IMAGE_SUFFIXES
        if kind == "image" or (kind is None and named_image):
            problems[str(path)] = (
                "an image, not a field file: give --checkpoint FILE (a PerspectiveNet "
                "checkpoint, e.g. the official cvpr2023.pth) to calibrate it through the network"
            )
        elif kind == "field" and named_image:
            problems[str(path)] = (
                f"holds a field file (a zip archive or pickle) but is named like an image "
                f"({path.suffix}); rename it (.npz, .pt) to calibrate it"
            )
        else:
            kept.append(path)
    return kept


def _only_images(paths: list[Any], problems: dict[str, str]) -> list[Any]:
    """The paths that do not hold field files (those are named in ``problems``)."""
    from ..io.images import content_kind

    kept = []
    for path in paths:
        if content_kind(path) == "field":
            problems[str(path)] = (
                "holds a field file (a zip archive or pickle), not an image: calibrate field "
                "files without --checkpoint"
            )
        else:
            kept.append(path)
    return kept


def _image_results(paths: list[Any], args: argparse.Namespace, options: dict[str, Any]) -> Any:
    """``calibrate_images``, with each image's EXIF focal prior and a clear error without PyTorch.

    Consecutive images with the same EXIF prior (a camera's photos at one zoom) share one
    ``calibrate_images`` call, and so one load of the network.
    """
    import itertools

    from ..batch import calibrate_images
    from ..errors import InvalidInputError

    try:
        from .. import torch  # noqa: F401
    except ImportError as error:
        raise InvalidInputError(f"--checkpoint: {error}") from None
    given = set(options.get("priors", {}))
    use_exif = not args.no_exif_prior and not given & {"focal", "fx", "fy", "vfov"}
    priors = [_exif_prior(p, args) if use_exif else None for p in paths]
    runs = []
    for prior, run in itertools.groupby(zip(paths, priors, strict=True), key=lambda x: x[1]):
        group = [path for path, _ in run]
        run_options = dict(options)
        if prior is not None:
            (mean, sigma), source = prior
            names = ("fx", "fy") if args.separate_focals else ("focal",)
            exif = dict.fromkeys(names, (mean, sigma))
            run_options["priors"] = {**options.get("priors", {}), **exif}
            shown = group[0] if len(group) == 1 else f"{group[0]} and {len(group) - 1} more"
            print(
                f"pfields calibrate: {shown}: focal prior {mean:.1f} ± {sigma:.1f} px from EXIF "
                f"{source} (--no-exif-prior: none)",
                file=sys.stderr,
            )
        runs.append((group, run_options))

    def results(group: list[Any], run_options: dict[str, Any]) -> Any:
        return calibrate_images(
            group, args.checkpoint, version=args.net_version, fields_dir=args.fields_dir,
            **run_options,
        )  # fmt: skip

    first = results(*runs[0])  # the checkpoint and options checked now, before any output

    def every_run() -> Any:  # one network loaded at a time
        yield from first
        for run in runs[1:]:
            yield from results(*run)

    return every_run()


def _exif_prior(path: Any, args: argparse.Namespace) -> tuple[tuple[float, float], str] | None:
    """``((mean, sigma) px, source)`` of an image's EXIF focal; warnings as one line each."""
    import warnings

    from ..io.exif import exif_focal_length

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            focal = exif_focal_length(path, sensor_width_mm=args.sensor_width_mm)
        except OSError:
            focal = None  # calibrate_images names the unreadable file
    for warning in caught:
        print(f"pfields calibrate: warning: {warning.message}", file=sys.stderr)
    if focal is None:
        return None
    return (focal.focal_px, EXIF_PRIOR_SIGMA * focal.focal_px), focal.source


def _columns(args: argparse.Namespace) -> list[str]:
    """The value columns of the table and CSV: the names the report gives this model."""
    from ..cameras import model_class

    cls: Any = model_class(args.model)
    focal = ["fx", "fy"] if args.separate_focals else ["focal"]
    own = [p.name for p in cls.parameters]
    return ["roll_deg", "pitch_deg", "vfov_deg", *focal, "cx", "cy", *own]


def _writer(args: argparse.Namespace, columns: list[str], single: bool) -> Any:
    """A function printing one ``FileCalibration`` in the chosen format."""
    if args.json:
        return lambda r: print(json.dumps(r.as_dict(), allow_nan=True))
    if args.csv:
        out = csv.writer(sys.stdout, lineterminator="\n")
        out.writerow(["file", "success", *columns, "pixel_count", "message"])

        def row(r: Any) -> None:
            if r.report is None:
                out.writerow([r.path, "", *([""] * len(columns)), "", r.error])
                return
            values = r.report["values"]
            cells = ["" if values.get(c) is None else repr(values[c]) for c in columns]
            out.writerow(
                [r.path, r.report["success"], *cells, r.report["pixel_count"], r.report["message"]]
            )

        return row
    if single:
        return lambda r: _print_report(r, args.model)
    return _Table(columns)


class _Table:
    """Rows printed as they come; the header before the first one."""

    def __init__(self, columns: list[str]):
        self.columns = columns
        self.started = False
        self.headings = [
            c.removesuffix("_deg") + ("°" if c.endswith("_deg") else "") for c in columns
        ]

    def __call__(self, r: Any) -> None:
        if not self.started:
            print(f"{'status':7}" + "".join(f"{h:>11}" for h in self.headings) + "  file")
            self.started = True
        if r.report is None:
            print(f"{'error':7}" + "".join(f"{'—':>11}" for _ in self.columns) + f"  {r.path}")
            return
        values = r.report["values"]
        cells = "".join(f"{_cell(values.get(c)):>11}" for c in self.columns)
        print(f"{'ok' if r.report['success'] else 'FAILED':7}{cells}  {r.path}")


def _cell(value: float | None) -> str:
    """A table cell of at most 10 characters: 4 decimals, or 4 significant digits."""
    if value is None:
        return "—"
    text = f"{value:.4f}"
    return text if len(text) <= 10 else f"{value:.4g}"


def _print_report(r: Any, model: str) -> None:
    if r.report is None:
        return  # named on stderr
    report = r.report
    status = "ok" if report["success"] else "FAILED"
    print(f"{r.path}: {report['model'] or model} fit {status} — {report['message']}")
    fixed = set(report["fixed"])
    for name, value in report["values"].items():
        spread = report["stderr"][name]
        note = "  (fixed)" if name in fixed else f" ± {spread:.3g}"
        print(f"  {name:9} {value:12.6f}{note}")
    print(
        f"  {report['pixel_count']} pixels, {report['iterations']} iterations, "
        f"{report['elapsed_ms']:.1f} ms"
    )
    network = report.get("network")
    if network is not None:
        guess = network["camera"]
        start = "" if guess is None else "; ParamNet's camera started the fit"
        print(f"  field predicted by {network['version']}{start}")
