"""The room layer: scene graph <-> slots, mixed-domain graph diffusion, partial conditioning.

* :mod:`.encoding`: rooms and connections to padded slot tensors and back;
* :mod:`.variants`: the four discrete/continuous parameterisations and the loss weights;
* :mod:`.model`: :class:`RoomDiffusion`, the joint denoiser with its noise processes;
* :mod:`.conditioning`: masks and the union operator rho for completion;
* :mod:`.predictor`: :class:`RoomPredictor`, the public API (``generate``, ``complete``);
* :mod:`.data`: training data sets (codes pre-computed in the four rotations).
"""

from .predictor import RoomPredictor

__all__ = ["RoomPredictor"]
