"""Lattice (grid) inference from a labeller's clicks: the thesis method and ours."""
