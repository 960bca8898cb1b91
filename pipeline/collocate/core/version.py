"""The installed version of collocate (recorded in every artifact; part of the runner's code version)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("collocate")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
