"""Geometry: polygons, boundary sampling and the post-processing of decoded boundaries."""
