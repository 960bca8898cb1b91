"""How the ``collocate`` process presents what other code prints: collocate's warnings as one line, and
hydra-joblib-launcher's announcement of a sweep as one short line.

Set once, at the command line's edge (:func:`collocate.cli.main.main`, :func:`collocate.cli.main._hydra_main`);
the library layers below never touch logging or the warnings machinery.
"""

from __future__ import annotations

import logging
import re
import warnings

from collocate.report.text import printable

_default_formatwarning = warnings.formatwarning


def formatwarning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  line: str | None = None) -> str:
    """collocate's own warnings (e.g. h⁻¹ leaving the domain) as one line ``warning: ...``, like its errors;
    other packages' warnings keep Python's format (file, line and source)."""
    if category.__module__.startswith("collocate."):
        return f"warning: {printable(message)}\n"
    return _default_formatwarning(message, category, filename, lineno, line)


class JoblibLine(logging.Filter):
    """hydra's joblib launcher announces a sweep with the repr of every joblib.Parallel argument (one
    200-character line); this filter shortens it to what the user chose: jobs, workers, backend."""

    _PATTERN = re.compile(r"^Joblib\.Parallel\((?P<cfg>.*)\) is launching (?P<jobs>\d+) jobs$")

    def filter(self, record: logging.LogRecord) -> bool:
        match = self._PATTERN.match(str(record.msg))
        if match:
            cfg = dict(part.split("=", 1) for part in match["cfg"].split(",") if "=" in part)
            record.msg = (f"joblib: launching {match['jobs']} jobs on n_jobs={cfg.get('n_jobs', '?')} "
                          f"({cfg.get('backend', '?')} processes)")
            record.args = ()
        return True


#: The logger of hydra-joblib-launcher that prints the joblib.Parallel line (a module logger: the filter added
#: before hydra configures logging stays, since hydra's logging config leaves existing loggers alone).
JOBLIB_LOGGER = "hydra_plugins.hydra_joblib_launcher._core"


def shorten_joblib_line() -> None:
    """Add :class:`JoblibLine` to the joblib launcher's logger (once)."""
    log = logging.getLogger(JOBLIB_LOGGER)
    if not any(isinstance(f, JoblibLine) for f in log.filters):
        log.addFilter(JoblibLine())
