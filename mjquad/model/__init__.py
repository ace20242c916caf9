"""The simulated model: the scene composed and compiled (world), the vehicles' parameters read
back from it (vehicle), and the controllers' model checked against MuJoCo's linearisation.
"""

__all__: list[str] = []
