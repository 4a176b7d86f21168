"""jaxwalk's version: what its installed distribution records."""

import importlib.metadata

__all__ = ["__version__"]

try:
    __version__ = importlib.metadata.version("jaxwalk")
except importlib.metadata.PackageNotFoundError:
    # A checkout put on `sys.path` without being installed: no distribution to ask.
    __version__ = "0+unknown"
