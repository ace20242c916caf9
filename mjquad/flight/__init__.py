"""One flight on disk: prepare, fly, metrics, figures, video, and the run directory."""

__all__: list[str] = []
