"""The optional compiled accelerator (numba): whether it is used, and its one entry point.

``pip install "pfields[fast]"`` adds numba; then the paths that have a compiled kernel run
it instead of their NumPy passes, with the same results (each kernel module is tested
against its NumPy route). A layer's kernels live in its own ``_compiled_kernels`` module
(``pfields.cameras._compiled_kernels``: the pinhole and warped-pinhole field, the
Brown–Conrady undistortion maps), which imports numba and the shared pieces of
[`_numba`][pfields._numba]; the layer reaches them only through a
[`Kernels`][pfields._compiled.Kernels] of this module. The environment variable
``PFIELDS_COMPILED=0`` selects the NumPy routes (read at every call); any other value, or
none, uses the kernels when numba imports.

Only grids of at least ``MIN_PIXELS`` pixels take a kernel (the choice depends on the call
alone, so the same call gives the same bits in every process): ``import pfields`` does not
import numba, and the first such grid imports it and loads (or, the first time, compiles:
1–3 s a signature) its kernels: about 1 s of CPU once per process on the benchmark
machine, repaid by some 50 pinhole fields of 1080p in float32 (20 ms faster each) and
never by a dataset worker that makes small views. When numba is missing, fails to import or a
kernel fails to compile, the NumPy route runs, silently: one debug message on the
``pfields._compiled`` logger, then no further attempt in the process.
"""

from __future__ import annotations

import functools
import importlib
import logging
import os
from types import ModuleType
from typing import Any

import numpy as np

__all__ = ["ENV", "MIN_PIXELS", "Kernels", "enabled"]

#: The switch: ``PFIELDS_COMPILED=0`` selects the NumPy routes.
ENV = "PFIELDS_COMPILED"
#: Grids of fewer pixels keep the NumPy route (0.5 Mpx: 1280×720 takes the kernels,
#: 1024×512 does not).
MIN_PIXELS = 1 << 19

_log = logging.getLogger(__name__)
#: Set when a kernel failed (to compile): the NumPy routes for the rest of the process.
_failed: list[BaseException] = []


def enabled() -> bool:
    """False when ``PFIELDS_COMPILED=0`` or a kernel has failed in this process."""
    return os.environ.get(ENV, "").strip() != "0" and not _failed


@functools.cache
def _load(name: str) -> ModuleType | None:
    """Import the kernel module ``name`` (and numba) once; None, logged, if that fails."""
    try:
        return importlib.import_module(name)
    except Exception as error:  # ImportError, or a numba/llvmlite that cannot start
        _log.debug("pfields: numba unavailable (%r); the NumPy routes run", error)
        return None


class Kernels:
    """The compiled kernels of one layer: its ``_compiled_kernels`` module, by name.

    Parameters
    ----------
    name : str
        The module's full name, e.g. ``"pfields.cameras._compiled_kernels"``; it is
        imported on the first call that wants it, never before.
    """

    def __init__(self, name: str) -> None:
        self.name = name

    def module(self) -> ModuleType | None:
        """The kernels' module, or None: switched off, numba missing or broken."""
        return _load(self.name) if enabled() else None

    def use(self, pixels: int) -> bool:
        """True when a grid of ``pixels`` pixels takes the kernels (module docstring)."""
        return pixels >= MIN_PIXELS and self.module() is not None

    def run(self, kernel: str, *arguments: Any) -> bool:
        """Run ``kernel`` on ``arguments``; False (nothing to trust written) if it did not.

        False when [`module`][pfields._compiled.Kernels.module] is None, when an array
        argument is not C-contiguous (the kernels are compiled for those), or when the
        kernel raises (a compilation failure: logged once at debug level, and no kernel is
        tried again in this process). The caller then runs its NumPy route, which
        overwrites every output.
        """
        module = self.module()
        if module is None:
            return False
        if not all(a.flags.c_contiguous for a in arguments if isinstance(a, np.ndarray)):
            return False
        try:
            getattr(module, kernel)(*arguments)
        except Exception as error:  # numba's TypingError, LoweringError, an LLVM failure
            _failed.append(error)
            _log.debug(
                "pfields: compiled kernel %s failed (%r); the NumPy routes run", kernel, error
            )
            return False
        return True
