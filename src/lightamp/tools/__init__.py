"""Measurement and presentation tools: image metrics, plots, figure composition."""
