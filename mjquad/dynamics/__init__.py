"""The vehicle as the controllers drive it: state read-out, the mixer, the plant interface."""

__all__: list[str] = []
