"""The artifacts layer of collocate (see "Architecture" in README.md)."""
