"""Config group `system` of collocate (a package only so that setuptools ships its YAML files)."""
