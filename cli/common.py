"""What every command of the command line shares: exit codes, the output that survives a closed pipe,
and the exception that ends a run with a code. Light on purpose (no hydra, no stage): `collocate --help`
imports it."""

from __future__ import annotations

import os
import sys

import click

EXIT_OK, EXIT_FAILURE, EXIT_USAGE, EXIT_NOT_COLLOCATED, EXIT_NOT_CERTIFIED, EXIT_NOT_VERIFIED = 0, 1, 2, 3, 4, 5
#: Exit code of each verdict of :func:`collocate.report.text.outcome`.
EXIT_OF_OUTCOME = {
    "ok": EXIT_OK,
    "not_collocated": EXIT_NOT_COLLOCATED,
    "not_verified": EXIT_NOT_VERIFIED,
    "not_certified": EXIT_NOT_CERTIFIED,
    "failed": EXIT_FAILURE,
}
DEBUG_ENV = "COLLOCATE_DEBUG"  # set by --debug; read by the task in this and in launcher processes
STRICT_ENV = "COLLOCATE_STRICT"  # set by --strict (stage commands)


def echo(message: str, err: bool = False) -> None:
    """``click.echo`` that survives a closed pipe (``collocate check ... | head -1``).

    The reader has gone: the rest of the output is dropped (stdout pointed at /dev/null, so neither
    this nor the interpreter's final flush raises again) and the command keeps its own exit status.
    """
    try:
        click.echo(message, err=err)
    except BrokenPipeError:
        stream = sys.stderr if err else sys.stdout
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, stream.fileno())
        finally:
            os.close(devnull)


class StageExit(SystemExit):
    """Raised by a task to end a single run with a code; hydra lets SystemExit through untouched."""


