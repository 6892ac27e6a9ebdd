"""The installed version, in a module of its own so that any layer can name it without importing the package."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("scan2ifc")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0+unknown"
