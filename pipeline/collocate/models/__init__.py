"""The models layer of collocate (see "Architecture" in README.md)."""
