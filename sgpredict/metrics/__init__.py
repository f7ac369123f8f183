"""Evaluation metrics (the paper's "Evaluation Metrics" paragraph), see docs/evaluation.md.

* :mod:`.graph`: degree and clustering MMD^2 (Gaussian total-variation kernel);
* :mod:`.geometry`: pairwise room IoU, gap between connected rooms;
* :mod:`.labels`: room-label KL, room-count KL, edge-matrix L1/L2;
* :mod:`.fid`: FID/KID with the FID Inception network (offline, cached features);
* :mod:`.objects`: object-layer metrics; :mod:`.partial`: completion consistency;
* :mod:`.report`: :func:`evaluate`, the report the CLI prints.
"""
