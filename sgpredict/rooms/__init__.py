"""The room layer: scene graph <-> slots, mixed-domain graph diffusion, partial conditioning.

* :mod:`.encoding`: rooms and connections to padded slot tensors and back;
* :mod:`.variants`: the four discrete/continuous parameterisations and the loss weights;
* :mod:`.model`: :class:`RoomDiffusion`, the joint denoiser with its noise processes;
* :mod:`.conditioning`: a partial scene to slot conditioning, the masks and the union
  operator rho for completion;
* :mod:`.decoding`: a sample to rooms and connections;
* :mod:`.cleanup`: the clean-up steps of decoded layouts and the presets ``raw``,
  ``completion``, ``generation``;
* :mod:`.candidates`: best-of-K generation and completion;
* :mod:`.checkpoint`: room-model checkpoints (config, save, load);
* :mod:`.predictor`: :class:`RoomPredictor`, the public API (``generate``, ``complete``);
* :mod:`.completer`: :class:`~.completer.RoomCompleter`, the interface the pipeline uses;
* :mod:`.data`: training data sets (codes pre-computed in the four rotations).
"""

from .predictor import RoomPredictor

__all__ = ["RoomPredictor"]
