"""``quadfmu campaign``: many runs of an SSP system on Dask, from a TOML spec (``spec``), a design
(``samplers``), the cluster and its workers (``executor``), the table on disk (``store``), what
a run measures (``metrics``), the summary (``summary``) and the command (``command``)."""
