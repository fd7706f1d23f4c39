"""Figures (PNG) and interactive views of raw samples and tables."""
