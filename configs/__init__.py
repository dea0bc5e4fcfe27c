"""The default configs and missions: this folder ships inside the package as
`asmc_offboard.defaults` (pyproject.toml maps it), found through importlib.resources
(`asmc_offboard.bundled`). Copy them out to edit with `asmc-offboard configs export DIR`."""
