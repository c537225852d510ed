"""Plots of vislog results (matplotlib's Figure API, Agg; never shown): see ``vislog.viz.plots``."""
