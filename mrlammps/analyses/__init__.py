"""Analyses of a run's frames and time series: the dumps as MDAnalysis Universes (``dumps``),
the microstructure (``structure``), pictures of frames and movies (``snapshots``) and the
figures (``plots``)."""
