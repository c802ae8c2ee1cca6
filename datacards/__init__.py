"""Dataset cards (Hugging Face style) for dataset versions."""
