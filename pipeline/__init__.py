"""collocate: input decoupling of Lagrangian systems via coordinate transformation.

Implements Pustina, Della Santina, Boyer, De Luca, Renda, "Input Decoupling of Lagrangian Systems via
Coordinate Transformation: General Characterization and its Application to Soft Robotics",
IEEE Transactions on Robotics, 2024 (DOI 10.1109/TRO.2024.3370089).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("collocate")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"


def open_artifact(path):  # noqa: ANN001, ANN201 - thin re-export, documented in collocate.schema
    """Open an artifact written by any stage; see :func:`collocate.schema.open_artifact`."""
    from collocate.schema import open_artifact as _open

    return _open(path)


__all__ = ["__version__", "open_artifact"]
