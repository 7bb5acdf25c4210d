"""The notebooks' workbook: sessions (:mod:`.session`), sweeps and their run directories, the
Ray cluster, the notebooks' runner and views, the figure registry and its redraw, and the
experiment profiles (:mod:`.profiles`)."""
