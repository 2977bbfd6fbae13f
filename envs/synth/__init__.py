"""Synthetic dashcam clips with exact ground truth (the embedded default data)."""
