"""Figures (Matplotlib, imported only when a plot is drawn)."""
