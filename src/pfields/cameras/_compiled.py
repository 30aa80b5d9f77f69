"""The optional compiled accelerator (numba): whether it is used, and its one entry point.

``pip install "pfields[fast]"`` adds numba; then the grid paths that have a compiled kernel
(``_compiled_kernels``: the pinhole and warped-pinhole field, the Brown–Conrady
undistortion maps) run it instead of their NumPy passes, with the same results (tested
against the NumPy route: ``tests/cameras/test_compiled.py``). The environment variable
``PFIELDS_COMPILED=0`` selects the NumPy route (read at every call); any other value, or
none, uses the kernels when numba imports.

Only grids of at least ``MIN_PIXELS`` pixels take a kernel (the choice depends on the call
alone, so the same call gives the same bits in every process): ``import pfields`` does not
import numba, and the first such grid imports it and loads (or, the first time, compiles:
1–3 s a signature) its kernels: about 1 s of CPU once per process on the benchmark
machine, repaid by some 50 pinhole fields of 1080p in float32 (20 ms faster each) and
never by a dataset worker that makes small views. When numba is missing, fails to import or a
kernel fails to compile, the NumPy route runs, silently: one debug message on the
``pfields.cameras._compiled`` logger, then no further attempt in the process.
"""

from __future__ import annotations

import functools
import logging
import os
from types import ModuleType
from typing import Any

import numpy as np

__all__ = ["ENV", "MIN_PIXELS", "kernels", "run", "use"]

#: The switch: ``PFIELDS_COMPILED=0`` selects the NumPy routes.
ENV = "PFIELDS_COMPILED"
#: Grids of fewer pixels keep the NumPy route (0.5 Mpx: 1280×720 takes the kernels,
#: 1024×512 does not).
MIN_PIXELS = 1 << 19

_log = logging.getLogger(__name__)
#: Set when a kernel failed (to compile): the NumPy routes for the rest of the process.
_failed: list[BaseException] = []


def kernels() -> ModuleType | None:
    """The compiled kernels' module, or None: switched off, numba missing or broken."""
    if os.environ.get(ENV, "").strip() == "0" or _failed:
        return None
    return _load()


def use(pixels: int) -> bool:
    """True when a grid of ``pixels`` pixels takes the compiled kernels (module docstring)."""
    return pixels >= MIN_PIXELS and kernels() is not None


@functools.cache
def _load() -> ModuleType | None:
    """Import ``_compiled_kernels`` (and numba) once; None, logged, if that fails."""
    try:
        from . import _compiled_kernels
    except Exception as error:  # ImportError, or a numba/llvmlite that cannot start
        _log.debug("pfields: numba unavailable (%r); the NumPy routes run", error)
        return None
    return _compiled_kernels


def run(name: str, *arguments: Any) -> bool:
    """Run kernel ``name`` on ``arguments``; False (nothing to trust written) if it did not.

    False when [`kernels`][pfields.cameras._compiled.kernels] is None, when an array
    argument is not C-contiguous (the kernels are compiled for those), or when the kernel
    raises (a compilation failure: logged once at debug level, and the kernels are not
    tried again in this process). The caller then runs its NumPy route, which overwrites
    every output.
    """
    module = kernels()
    if module is None:
        return False
    if not all(a.flags.c_contiguous for a in arguments if isinstance(a, np.ndarray)):
        return False
    try:
        getattr(module, name)(*arguments)
    except Exception as error:  # numba's TypingError, LoweringError, an LLVM failure
        _failed.append(error)
        _log.debug("pfields: compiled kernel %s failed (%r); the NumPy routes run", name, error)
        return False
    return True
