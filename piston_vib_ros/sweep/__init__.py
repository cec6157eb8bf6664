"""`piston-vib sweep`: design sweeps over parameters and operating points (docs/sweep.md).

Modules, each with one job: `quantities` (what can be varied), `spec` (SPEC.yaml validated and
resolved), `sampling` (grid, Latin hypercube, Sobol, Saltelli: the plan of cases), `sobol` (a
saltelli sweep's Sobol indices, sobol.csv), `cases` (one case:
solve and KPIs, the only code the workers run), `engines` (local processes, Dask), `runner`
(batches, retries, journal), `results` (results.csv), `session` (one run over an output
folder: resume checks, progress, plots), `plots`.

Nothing here is imported by the node or the core; dask is imported only by `engines.DaskEngine`,
SALib only by a saltelli sweep.
"""
