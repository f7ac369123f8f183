"""Training data: the synthetic apartment generator (:mod:`.synth`, :mod:`.layout`,
:mod:`.furniture`), dataset splits (:mod:`.splits`), the partial-observation protocol
(:mod:`.masking`) and calibration statistics (:mod:`.stats`). See docs/data.md."""
