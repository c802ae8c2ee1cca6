"""Replay on recorded grids: the vectorised walks and their report."""
