"""Policies that fly the drone one view at a time: moves, the registry, the crop model, the parallax rule."""
