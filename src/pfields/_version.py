"""The version of pfields (read by ``pyproject.toml``; no metadata lookup at import)."""

__version__ = "0.2.0.dev0"
