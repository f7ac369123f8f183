"""The object layer: furnishing rooms with a MiDiffusion-style mixed diffusion model.

* :mod:`.encoding`: a room and its objects <-> M = 21 slots in the room frame.
* :mod:`.model`: the denoiser with its Gaussian and mask-and-replace processes (loss, sampling).
* :mod:`.predictor`: :class:`~.predictor.ObjectPredictor`, scene graph in, furnished graph out.
* :mod:`.baseline`: :class:`~.baseline.FrequencyBaseline`, the frequency/size baseline.
"""
