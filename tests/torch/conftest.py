"""Shared fixtures of the torch layer's tests."""

import pytest


@pytest.fixture(scope="module")
def one_torch_thread():
    """One intra-op thread: small inputs run ~30× faster than with oversubscribed threads."""
    torch = pytest.importorskip("torch")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


#: Registered models whose kernels do not run on the generic route on this branch yet
#: (NumPy calls inside their kernels; their port is another branch's work): the
#: registry-wide tests of the torch layer leave exactly these out, by name, and test every
#: other registered model. ``test_not_ported_models_are_still_not_ported`` fails as soon
#: as one of them runs differentiably on torch, to have it removed from this set.
NOT_PORTED = frozenset(
    {
        "brown_conrady",
        "double_sphere",
        "equirectangular",
        "eucm",
        "division",
        "fov",
        "kannala_brandt",
        "rad_tan_thin_prism_fisheye",
        "thin_prism_fisheye",
        "warped",
    }
)


def ported_models() -> list[str]:
    """The registered models the torch layer's registry-wide tests run (sorted)."""
    from pfields.cameras import MODELS

    return sorted(set(MODELS) - NOT_PORTED)


def cameras_of(model: str, n: int, seed: int, width: int = 20, height: int = 15) -> list:
    """``n`` cameras of a samplable ``model``: mixed focal, roll, pitch, principal point."""
    import numpy as np

    import pfields as pf

    return pf.sample_cameras(
        n,
        np.random.default_rng(seed),
        model=model,
        width=width,
        height=height,
        principal_point_range=(-0.15, 0.15),
        vfov_range=(np.radians(40), np.radians(100)),
    )
