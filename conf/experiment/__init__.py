"""Config group `experiment` of collocate (a package only so that setuptools ships its YAML files)."""
