"""The control layer of collocate (see "Architecture" in README.md)."""
