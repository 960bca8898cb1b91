"""The sim layer of collocate (see "Architecture" in README.md)."""
