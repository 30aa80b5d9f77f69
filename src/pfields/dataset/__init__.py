"""Training pairs (view, exact Perspective Field) from panoramas: the dataset job.

For every panorama in a folder and every view index, a camera is drawn from the paper's
distribution with a seed made of ``(seed, panorama name, view index)``; the view is
rendered ([`pfields.render`][pfields.render]), its field computed
([`pfields.perspective_field`][pfields.perspective_field])
and both written with the camera. The output folder holds::

    images/<panorama>_<view>.png     the view (the panorama's bit depth)
    fields/<panorama>_<view>.npz     pfields.save_field(..., camera=camera)
    manifest.jsonl                   one JSON object per view, sorted by name
    dataset.json                     the run's settings (a resumed run must match them)

The per-view work is the pure function [`make_view`][pfields.dataset.make_view]; the camera of a
view comes from
the pure function [`view_camera`][pfields.dataset.view_camera], so any scheduler (a process pool
here, Dask or Ray
on a cluster) can map them and get the same files. ``pfields dataset`` runs
[`run`][pfields.dataset.run].

- ``config``: [`DatasetConfig`][pfields.dataset.DatasetConfig];
- ``views``: [`view_camera`][pfields.dataset.view_camera], [`make_view`][pfields.dataset.make_view],
  [`view_record`][pfields.dataset.view_record];
- ``files``: atomic writes;
- ``job``: [`run`][pfields.dataset.run], [`Summary`][pfields.dataset.Summary].
"""

from __future__ import annotations

from .config import DatasetConfig
from .job import MANIFEST, SUFFIXES, Summary, run
from .views import make_view, view_camera, view_record

__all__ = [
    "MANIFEST",
    "SUFFIXES",
    "DatasetConfig",
    "Summary",
    "make_view",
    "run",
    "view_camera",
    "view_record",
]
