"""The installed distribution's version is the one pfields reports (pyproject reads it)."""

import importlib.metadata

import pfields as pf


def test_the_installed_version_is_pfields_version():
    assert importlib.metadata.version("pfields") == pf.__version__
