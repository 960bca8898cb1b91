"""The theory layer of collocate (see "Architecture" in README.md)."""
