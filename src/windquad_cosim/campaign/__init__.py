"""Parameter campaigns: experiments and their designs, the runner and its worker
processes (local or Dask), the results files (Parquet, journal, manifest) and
the per-run metrics.

May import: `windquad_cosim.master`, `windquad_cosim.errors`, `windquad_cosim.paths`.
Never the study, bench or cli layers."""
