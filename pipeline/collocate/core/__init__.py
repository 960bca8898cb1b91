"""The core layer of collocate (see "Architecture" in README.md)."""
