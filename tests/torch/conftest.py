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


def sampled_models() -> list[str]:
    """The registered models the sampler draws (every one but ``warped``), sorted: the
    registry-wide tests of the torch layer run each of them."""
    from pfields.panorama.samplers import samplable_models

    return sorted(samplable_models())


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
