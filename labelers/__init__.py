"""Declarative labelers (ds, ir, ss, ec) that turn score grids into direction labels."""
