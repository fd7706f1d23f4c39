"""Cleaning raw samples: automatic outlier detection and the non-destructive edit list."""
