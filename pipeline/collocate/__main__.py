"""``python -m collocate`` runs the command line."""

from collocate.cli.main import main

main()
