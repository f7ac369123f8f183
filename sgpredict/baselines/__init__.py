"""Baselines to compare the diffusion predictors against."""
