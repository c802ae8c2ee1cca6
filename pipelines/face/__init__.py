"""Face recognition: detection and embedding backends, observing a rendered view, the gallery."""
