"""Building blocks every layer uses; imports nothing of the project."""
