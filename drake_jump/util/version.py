"""Package version (from the installed distribution's metadata)."""

from importlib import metadata

try:
    __version__ = metadata.version("drake_jump")
except metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.1.0+source"
