"""collocate: input decoupling of Lagrangian systems via coordinate transformation.

Implements Pustina, Della Santina, Boyer, De Luca, Renda, "Input Decoupling of Lagrangian Systems via
Coordinate Transformation: General Characterization and its Application to Soft Robotics",
IEEE Transactions on Robotics, 2024 (DOI 10.1109/TRO.2024.3370089).
"""

from collocate.core.version import __version__
from collocate.stages.views import open_artifact

__all__ = ["__version__", "open_artifact"]
