"""COLMAP's camera files: ``cameras.txt``, ``cameras.bin`` and the lines of ``cameras.txt``.

A line of ``cameras.txt`` is ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` (``#`` starts a
comment line); ``cameras.bin`` is COLMAP's binary form (little-endian: ``uint64`` count, then
per camera ``uint32`` id, ``int32`` model id, ``uint64`` width and height, ``float64``
parameters). Both hold cameras by id. pfields reads and writes them exactly as COLMAP does
(``colmap/scene/reconstruction_io.cc``: cameras sorted by id, the text form's parameters
printed as C's ``%.17g``, which gives every float back bit for bit), so a file COLMAP wrote
and pfields read is written back byte for byte.

- [`read_cameras`][pfields.interop.colmap_files.read_cameras] and
  [`write_cameras`][pfields.interop.colmap_files.write_cameras]: ``{id: ColmapCamera}``;
- [`load_colmap_cameras`][pfields.interop.colmap_files.load_colmap_cameras]: every camera of
  a file in one call, as pfields batches grouped by COLMAP model and image size
  ([`ColmapCameras`][pfields.interop.colmap_files.ColmapCameras], which
  ``write_cameras`` writes back);
- [`load_colmap_camera`][pfields.interop.colmap_files.load_colmap_camera]: the pfields
  camera of one of them (or of a single line).

Parameters convert with [`pfields.interop.colmap`][pfields.interop.colmap]. A file that is
not a cameras file is a ``FileFormatError`` naming the line (text) or the byte offset
(binary) of the first fault.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._checks import check_path
from .._files import write_bytes
from ..cameras import Camera, IntrinsicCamera, stack
from ..errors import FileFormatError, InvalidInputError, InvalidTypeError, PFieldsError
from ._colmap_records import UINT32, binary_file, checked, from_binary, text_line
from .colmap import COLMAP_MODEL_IDS, COLMAP_MODELS, ColmapCamera, camera_from_colmap

__all__ = [
    "MAX_CAMERAS_BYTES",
    "CameraGroup",
    "ColmapCameras",
    "GroupKey",
    "format_camera_line",
    "load_colmap_camera",
    "load_colmap_cameras",
    "parse_camera_line",
    "read_cameras",
    "write_cameras",
]

#: The largest camera file read (a reconstruction's cameras, not its images or points).
MAX_CAMERAS_BYTES = 1 << 26


def parse_camera_line(line: str) -> tuple[int, ColmapCamera]:
    """``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` → ``(id, ColmapCamera)``.

    The id may be left out (``MODEL WIDTH HEIGHT PARAMS...``: id 1).

    Raises
    ------
    InvalidInputError
        For a line that is not a camera of a COLMAP model with its number of parameters.
    """
    if not isinstance(line, str):
        raise InvalidTypeError(f"line must be a str; got {type(line).__name__}")
    fields = line.split()
    if fields and fields[0].isdigit():
        camera_id, fields = int(fields[0]), fields[1:]
    else:
        camera_id = 1
    if len(fields) < 3 or fields[0] not in COLMAP_MODELS:
        raise InvalidInputError(
            "a COLMAP camera line is 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...' with MODEL one "
            f"of {', '.join(COLMAP_MODELS)}; got {line.strip()[:80]!r}"
        )
    model, width, height, *params = fields
    names = COLMAP_MODELS[model]
    if len(params) != len(names):
        raise InvalidInputError(
            f"a {model} camera has {len(names)} parameters ({', '.join(names)}); got "
            f"{len(params)} in {line.strip()[:80]!r}"
        )
    try:
        w, h = int(width), int(height)
        values = tuple(float(p) for p in params)
    except ValueError:
        raise InvalidInputError(
            f"a COLMAP camera line has integer WIDTH, HEIGHT and numeric parameters; got "
            f"{line.strip()[:80]!r}"
        ) from None
    if not 0 <= camera_id <= UINT32:
        raise InvalidInputError(f"CAMERA_ID must lie in [0, {UINT32}]; got {camera_id}")
    return camera_id, ColmapCamera(model, w, h, values)


def format_camera_line(camera_id: int, camera: ColmapCamera | Camera) -> str:
    """The ``cameras.txt`` line of a camera, as COLMAP writes it.

    Parameters are printed as C's ``%.17g`` (COLMAP's ``precision(17)``): ``500``,
    ``0.10000000000000001``, ``1e+20``; each reads back as the same float.

    Parameters
    ----------
    camera_id : int
        In ``[0, 2³²)``.
    camera : ColmapCamera or Camera
        A pfields camera converts with
        [`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap].

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For an id out of range or not an int, a camera that is neither, or parameters that
        are not finite.
    """
    camera_id, colmap = checked(camera_id, camera)
    return text_line(camera_id, colmap)


class GroupKey(NamedTuple):
    """What the cameras of one batch of a cameras file share."""

    #: COLMAP's model name (``"OPENCV"``): each camera is written back as this model.
    model: str
    width: int
    height: int


class CameraGroup(NamedTuple):
    """The cameras of one COLMAP model and image size of a cameras file, as one batch."""

    #: The COLMAP camera ids, in the batch's order.
    ids: tuple[int, ...]
    #: A pfields batch (``batch_shape == (len(ids),)``): ``cameras[i]`` is camera ``ids[i]``.
    cameras: IntrinsicCamera


@dataclasses.dataclass(frozen=True)
class ColmapCameras(Mapping[GroupKey, CameraGroup]):
    """Every camera of a COLMAP cameras file, batched: ``GroupKey → CameraGroup``.

    Cameras of one COLMAP model and one image size form a batch (width and height are
    a batch's shared ints). Groups are in the order of their first camera in the file.
    [`by_id`][pfields.interop.colmap_files.ColmapCameras.by_id] gives the flat view;
    [`write_cameras`][pfields.interop.colmap_files.write_cameras] writes it back (each
    camera as its group's COLMAP model, so an ``OPENCV`` camera whose ``p1 = p2 = 0``
    stays ``OPENCV``). Replace a group's batch (after a calibration, say) with
    ``ColmapCameras({**cams, key: cams[key]._replace(cameras=new)})``.

    Examples
    --------
    >>> from pfields.interop.colmap_files import ColmapCameras
    >>> from pfields.interop.colmap import ColmapCamera
    >>> cams = ColmapCameras.from_colmap({
    ...     3: ColmapCamera("SIMPLE_RADIAL", 640, 480, (500.0, 320.0, 240.0, -0.1)),
    ...     1: ColmapCamera("SIMPLE_RADIAL", 640, 480, (510.0, 320.0, 240.0, -0.12)),
    ...     2: ColmapCamera("PINHOLE", 320, 240, (250.0, 251.0, 160.0, 120.0)),
    ... })
    >>> [(key.model, group.ids, group.cameras.batch_shape) for key, group in cams.items()]
    [('SIMPLE_RADIAL', (3, 1), (2,)), ('PINHOLE', (2,), (1,))]
    >>> sorted(cams.by_id()), cams.by_id()[1].fx
    ([1, 2, 3], 510.0)
    """

    groups: Mapping[GroupKey, CameraGroup]

    def __post_init__(self) -> None:
        if not isinstance(self.groups, Mapping):
            raise InvalidTypeError(
                f"groups must map GroupKey(model, width, height) to CameraGroup(ids, cameras); "
                f"got {type(self.groups).__name__}"
            )
        seen: set[int] = set()
        for key, group in self.groups.items():
            if not (
                isinstance(key, tuple)
                and len(key) == 3
                and key[0] in COLMAP_MODEL_IDS
                and all(isinstance(v, int) and not isinstance(v, bool) for v in key[1:])
            ):
                raise InvalidInputError(
                    f"groups: a key is GroupKey(model, width, height) with a COLMAP model; "
                    f"got {key!r}"
                )
            _, width, height = key
            if not (
                isinstance(group, CameraGroup)
                and isinstance(group.cameras, Camera)
                and isinstance(group.ids, tuple)
                and all(isinstance(i, int) and not isinstance(i, bool) for i in group.ids)
            ):
                raise InvalidTypeError(
                    f"groups[{tuple(key)}] must be a CameraGroup(ids, cameras): a tuple of int "
                    f"ids and a camera batch; got {group!r:.80}"
                )
            cams = group.cameras
            if cams.batch_shape != (len(group.ids),):
                raise InvalidInputError(
                    f"groups[{tuple(key)}]: {len(group.ids)} ids for a camera batch of shape "
                    f"{cams.batch_shape}"
                )
            if (cams.width, cams.height) != (width, height):
                raise InvalidInputError(
                    f"groups[{tuple(key)}]: its cameras are {cams.width}×{cams.height}"
                )
            again = seen.intersection(group.ids)
            if again or len(set(group.ids)) != len(group.ids):
                raise InvalidInputError(f"groups[{tuple(key)}]: camera ids repeated ({again})")
            seen.update(group.ids)

    def __getitem__(self, key: tuple[str, int, int]) -> CameraGroup:
        if not isinstance(key, tuple) or len(key) != 3:
            raise KeyError(key)
        return self.groups[GroupKey(*key)]

    def __iter__(self) -> Iterator[GroupKey]:
        return iter(self.groups)

    def __len__(self) -> int:
        return len(self.groups)

    def by_id(self) -> dict[int, IntrinsicCamera]:
        """Every camera, ``{id: camera}`` in increasing id order (plain cameras)."""
        out: dict[int, Any] = {}
        for group in self.groups.values():
            out.update(zip(group.ids, group.cameras, strict=True))
        return dict(sorted(out.items()))

    def to_colmap(self) -> dict[int, ColmapCamera]:
        """Every camera as its group's COLMAP model, ``{id: ColmapCamera}`` by increasing id.

        Raises
        ------
        InvalidInputError
            For a camera its group's model cannot hold (the message names the camera id
            and the parameters).
        """
        out: dict[int, ColmapCamera] = {}
        for key, group in self.groups.items():
            for camera_id, camera in zip(group.ids, group.cameras, strict=True):
                out[camera_id] = checked(camera_id, camera, key.model)[1]
        return dict(sorted(out.items()))

    @classmethod
    def from_colmap(
        cls,
        cameras: Mapping[int, ColmapCamera],
        *,
        roll: float = 0.0,
        pitch: float = 0.0,
        like: Any = None,
    ) -> ColmapCameras:
        """Group COLMAP cameras by model and image size into pfields batches.

        Parameters
        ----------
        cameras : Mapping[int, ColmapCamera]
            By id (as [`read_cameras`][pfields.interop.colmap_files.read_cameras] gives).
        roll, pitch : float, optional
            Radians, for every camera (a COLMAP camera has no orientation to gravity).
        like : array, optional
            The batches take its namespace, float dtype and device (as
            [`pfields.stack`][pfields.cameras.stack]); default NumPy float64.

        Raises
        ------
        InvalidInputError
            For a camera outside its pfields model's domain: the message names its id.
        """
        return _grouped(cameras, {i: f"camera {i}" for i in cameras}, roll, pitch, like)


def _grouped(
    cameras: Mapping[int, ColmapCamera],
    where: Mapping[int, str],
    roll: float,
    pitch: float,
    like: Any,
) -> ColmapCameras:
    """``ColmapCameras.from_colmap``; ``where[id]`` names a camera's place in errors."""
    if not isinstance(cameras, Mapping):
        raise InvalidTypeError(f"cameras must map ids to cameras; got {type(cameras).__name__}")
    members: dict[GroupKey, list[int]] = {}
    for camera_id, camera in cameras.items():
        checked(camera_id, camera)
        members.setdefault(GroupKey(*camera[:3]), []).append(camera_id)
    groups: dict[GroupKey, CameraGroup] = {}
    for key, ids in members.items():
        params = np.array([cameras[i].params for i in ids], dtype=np.float64)
        try:
            batch = camera_from_colmap(*key, params, roll=roll, pitch=pitch)
        except PFieldsError as error:
            for i in ids:  # name the camera (the batch's message has its index in the group)
                try:
                    camera_from_colmap(*cameras[i], roll=roll, pitch=pitch)
                except PFieldsError as one:
                    raise InvalidInputError(f"{where[i]}: {one}") from None
            raise InvalidInputError(f"the {key.model} cameras: {error}") from None
        if like is not None:
            batch = stack(list(batch), like=like)
        groups[key] = CameraGroup(tuple(ids), batch)
    return ColmapCameras(groups)


def read_cameras(path: str | os.PathLike[str]) -> dict[int, ColmapCamera]:
    """The cameras of a ``cameras.txt`` or ``cameras.bin`` file, by id (file order).

    The binary form is recognised by its content (it holds zero bytes, which text never
    does), so the file may have any name.

    Raises
    ------
    FileFormatError
        For a file that is neither, naming the line or the byte offset: a truncated
        binary file (or one that declares more cameras than its bytes can hold: nothing is
        allocated for them), an unknown model, a repeated id, or a file larger than
        ``MAX_CAMERAS_BYTES``.
    """
    p = check_path("path", path)
    return {i: camera for i, (camera, _) in _read(p).items()}


def _read(p: Path) -> dict[int, tuple[ColmapCamera, str]]:
    """The cameras of a file, by id, each with where it is (``line 4``, ``byte 32``)."""
    if p.stat().st_size > MAX_CAMERAS_BYTES:
        raise FileFormatError(f"{p}: larger than {MAX_CAMERAS_BYTES} bytes; not a camera file")
    data = p.read_bytes()
    try:
        if b"\0" in data:
            return from_binary(data)
        return _from_text(data.decode("utf-8"))
    except UnicodeDecodeError as error:
        raise FileFormatError(
            f"{p}: not a COLMAP cameras file (byte {error.start} is not UTF-8 text, and the "
            "file is not binary)"
        ) from None
    except PFieldsError as error:
        raise FileFormatError(f"{p}: not a COLMAP cameras file ({error})") from None


def _from_text(text: str) -> dict[int, tuple[ColmapCamera, str]]:
    cameras: dict[int, tuple[ColmapCamera, str]] = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        if not line.split()[0].isdigit():
            raise InvalidInputError(f"line {number} does not start with a CAMERA_ID")
        try:
            camera_id, camera = parse_camera_line(line)
        except InvalidInputError as error:
            raise InvalidInputError(f"line {number}: {error}") from None
        if camera_id in cameras:
            raise InvalidInputError(
                f"line {number}: camera {camera_id} again (first on {cameras[camera_id][1]})"
            )
        cameras[camera_id] = (camera, f"line {number}")
    return cameras


def write_cameras(
    path: str | os.PathLike[str], cameras: Mapping[int, ColmapCamera | Camera] | ColmapCameras
) -> Path:
    """Write ``cameras.txt`` (any suffix but ``.bin``) or ``cameras.bin`` (``.bin``), as COLMAP.

    Cameras in increasing id order, COLMAP's header, parameters as ``%.17g``: the bytes
    COLMAP (``pycolmap.Reconstruction.write_text`` / ``write_binary``) writes for them.

    Parameters
    ----------
    path : str or PathLike
        The file, written under a temporary name and renamed into place.
    cameras : Mapping[int, ColmapCamera or Camera] or ColmapCameras
        By id (``0 ≤ id < 2³²``); pfields cameras convert with
        [`camera_to_colmap`][pfields.interop.colmap.camera_to_colmap] (roll and pitch are
        not part of a COLMAP camera); the batches of a
        [`ColmapCameras`][pfields.interop.colmap_files.ColmapCameras] convert with each
        group's COLMAP model.

    Returns
    -------
    Path

    Raises
    ------
    InvalidInputError, InvalidTypeError
        For a bad id, camera or parameter (named by its id); nothing is written then.
    """
    p = check_path("path", path)
    if isinstance(cameras, ColmapCameras):
        colmap = cameras.to_colmap()
    elif isinstance(cameras, Mapping):
        colmap = dict(sorted(checked(i, c) for i, c in cameras.items()))
    else:
        raise InvalidTypeError(f"cameras must map ids to cameras; got {type(cameras).__name__}")
    if p.suffix.lower() == ".bin":
        return write_bytes(p, binary_file(colmap))
    lines = [
        "# Camera list with one line of data per camera:",
        "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
        f"# Number of cameras: {len(colmap)}",
        *(text_line(i, c) for i, c in colmap.items()),
    ]
    return write_bytes(p, ("\n".join(lines) + "\n").encode("utf-8"))


def load_colmap_cameras(
    path: str | os.PathLike[str],
    *,
    roll: float = 0.0,
    pitch: float = 0.0,
    like: Any = None,
) -> ColmapCameras:
    """Every camera of a ``cameras.txt`` / ``cameras.bin`` file as pfields batches, in one call.

    Parameters
    ----------
    path : str or PathLike
        A COLMAP cameras file (either form, recognised by its content).
    roll, pitch : float, optional
        Radians, for every camera (a COLMAP camera has no orientation to gravity).
    like : array, optional
        The batches take its namespace, float dtype and device (a torch tensor, say);
        default NumPy float64.

    Returns
    -------
    ColmapCameras
        ``GroupKey(model, width, height) → CameraGroup(ids, cameras)``;
        ``.by_id()`` is the flat ``{id: camera}`` view, and
        ``write_cameras(path, result)`` writes the file back byte for byte.

    Raises
    ------
    FileFormatError
        For a file that is not a COLMAP cameras file, or a camera outside its pfields
        model's domain (a focal length ≤ 0, ...), naming its line or byte offset.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from pfields.interop.colmap import ColmapCamera
    >>> from pfields.interop.colmap_files import load_colmap_cameras, write_cameras
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "cameras.bin"
    >>> _ = write_cameras(path, {1: ColmapCamera("PINHOLE", 640, 480, (500, 500, 320, 240)),
    ...                          2: ColmapCamera("PINHOLE", 640, 480, (510, 510, 320, 240))})
    >>> cams = load_colmap_cameras(path)
    >>> group = cams["PINHOLE", 640, 480]
    >>> group.ids, group.cameras.fx.tolist()
    ((1, 2), [500.0, 510.0])
    """
    p = check_path("path", path)
    records = _read(p)
    try:
        return _grouped(
            {i: c for i, (c, _) in records.items()},
            {i: f"{w} (camera {i})" for i, (_, w) in records.items()},
            roll,
            pitch,
            like,
        )
    except InvalidInputError as error:
        raise FileFormatError(f"{p}: {error}") from None


def load_colmap_camera(
    source: str | os.PathLike[str],
    camera_id: int | None = None,
    *,
    roll: float = 0.0,
    pitch: float = 0.0,
) -> IntrinsicCamera:
    """The pfields camera of a COLMAP camera line or of one camera of a cameras file.

    Parameters
    ----------
    source : str or PathLike
        A ``cameras.txt`` / ``cameras.bin`` file, or one line of ``cameras.txt`` (with or
        without its id).
    camera_id : int, optional
        Which camera of the file (needed when it holds several).
    roll, pitch : float, optional
        Radians (a COLMAP camera has no orientation to gravity).

    Raises
    ------
    InvalidInputError
        For a ``camera_id`` the file does not hold (the message lists its ids), or none
        given for a file of several cameras.
    FileFormatError
        For a file that is not a COLMAP cameras file.
    """
    if isinstance(source, str) and len(source.split()) >= 4 and not os.path.exists(source):
        line_id, camera = parse_camera_line(source)
        if camera_id is not None and camera_id != line_id:
            raise InvalidInputError(f"camera_id {camera_id}: the line is camera {line_id}")
        return camera_from_colmap(*camera, roll=roll, pitch=pitch)
    cameras = read_cameras(source)
    if camera_id is None:
        if len(cameras) != 1:
            raise InvalidInputError(
                f"{source} holds {len(cameras)} cameras: choose one by id ({_ids(cameras)})"
            )
        camera_id = next(iter(cameras))
    if camera_id not in cameras:
        raise InvalidInputError(f"{source} has no camera {camera_id}; its ids: {_ids(cameras)}")
    return camera_from_colmap(*cameras[camera_id], roll=roll, pitch=pitch)


def _ids(cameras: Mapping[int, ColmapCamera]) -> str:
    ids = list(cameras)
    shown = ", ".join(map(str, ids[:20]))
    return shown + (f", ... ({len(ids)} in all)" if len(ids) > 20 else "") if ids else "none"
