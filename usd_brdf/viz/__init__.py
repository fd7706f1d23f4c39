"""Figures (PNG) and interactive views of raw samples and tables.

The heavy modules (matplotlib, plotly) load only when a figure is drawn.
"""

#: The figure kinds of ``usd-brdf plot`` (see :mod:`usd_brdf.viz.plots`).
PLOT_KINDS = ("runs", "polar", "lobe", "compare", "coverage")
