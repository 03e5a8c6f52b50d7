"""MJCF models and their assets, shipped as package data (no code at run time)."""
