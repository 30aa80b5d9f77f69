"""Training pairs (view, exact Perspective Field) from panoramas: the dataset job.

For every panorama and every view index, a camera is drawn from the paper's distribution
with a seed made of ``(seed, panorama name, view index)``; the view is rendered
([`pfields.render`][pfields.render]), its field computed
([`pfields.perspective_field`][pfields.perspective_field]) and both written with the
camera. The output folder (local, or any fsspec URL) holds::

    images/<panorama>_<view>.png     the view (.exr with image_format="exr")
    fields/<panorama>_<view>.npz     pfields.save_field(..., camera=camera)
                                     (.png with fields="compact"; nothing with "none")
    manifest.jsonl                   one JSON object per view, by panorama then view
    dataset.json                     the run's settings (a resumed run must match them)
    failed.jsonl                     panoramas that could not be used, with the reason

[`generate`][pfields.dataset.generate] runs a job on any ``concurrent.futures.Executor``
(local processes, a Dask client's executor, a Ray pool); ``pfields dataset`` is its
command line. [`open`][pfields.dataset.open_dataset] reads a dataset back, lazily.

- ``config``: [`DatasetConfig`][pfields.dataset.DatasetConfig];
- ``views``: [`view_camera`][pfields.dataset.view_camera], [`make_view`][pfields.dataset.make_view],
  [`view_record`][pfields.dataset.view_record] (the pure per-view functions);
- ``sources``: finding the panoramas (recursive, URLs);
- ``media``: panoramas in (``.hdr``, ``.exr``), views and compact fields out;
- ``job``: [`generate`][pfields.dataset.generate], [`Summary`][pfields.dataset.Summary];
- ``reader``: [`open`][pfields.dataset.open_dataset] (``open_dataset``),
  [`DatasetViews`][pfields.dataset.DatasetViews], [`ViewRecord`][pfields.dataset.ViewRecord].
"""

from __future__ import annotations

from .config import FIELD_FORMATS, IMAGE_FORMATS, DatasetConfig
from .job import FAILED, MANIFEST, Summary, generate
from .media import COMPACT_LATITUDE_ERROR_DEG, COMPACT_UP_ERROR_DEG, decode_compact, encode_compact
from .reader import DatasetViews, ViewRecord, open_dataset
from .sources import SUFFIXES, Panorama, discover
from .views import make_view, view_camera, view_record

#: ``pfields.dataset.open(out)``: [`open_dataset`][pfields.dataset.reader.open_dataset].
open = open_dataset

__all__ = [
    "COMPACT_LATITUDE_ERROR_DEG",
    "COMPACT_UP_ERROR_DEG",
    "FAILED",
    "FIELD_FORMATS",
    "IMAGE_FORMATS",
    "MANIFEST",
    "SUFFIXES",
    "DatasetConfig",
    "DatasetViews",
    "Panorama",
    "Summary",
    "ViewRecord",
    "decode_compact",
    "discover",
    "encode_compact",
    "generate",
    "make_view",
    "open",
    "open_dataset",
    "view_camera",
    "view_record",
]
