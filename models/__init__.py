"""Flax networks of mjx_dex agents."""
