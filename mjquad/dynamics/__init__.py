"""The vehicle as the controllers drive it: state read-out, the mixer, the plant interface, the
nonlinear rigid-body model (rigid_body).
"""

__all__: list[str] = []
