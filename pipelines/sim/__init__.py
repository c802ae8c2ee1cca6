"""Simulation: the camera grid, MuJoCo scenes, rendering, occluder placement and scene staging."""
