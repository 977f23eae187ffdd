"""Hydra configs shipped with the package (hriml-train --help lists the groups)."""
