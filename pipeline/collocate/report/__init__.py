"""The report layer of collocate (see "Architecture" in README.md)."""
