"""Synthetic RGB-D test scenes (placeholder, filled below)."""
