"""The closed loop: a prepared flight, the simulator and its step API, the log."""

__all__: list[str] = []
