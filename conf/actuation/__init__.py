"""Config group `actuation` of collocate (a package only so that setuptools ships its YAML files)."""
