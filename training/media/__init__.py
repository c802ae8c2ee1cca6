"""Episode media: annotated camera videos, crop filmstrips, policies side by side, walks on the score landscape."""
