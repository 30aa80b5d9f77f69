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
