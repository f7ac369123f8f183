"""sgpredict: 3D scene graph prediction from partially observed environments."""

__version__ = "0.1.0"
