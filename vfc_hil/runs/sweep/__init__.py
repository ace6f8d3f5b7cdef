"""`vfc-hil sweep`: `simulate` over a grid of overrides or a suite of cases, in parallel.

Each case is what `vfc-hil simulate --config BASE --set ... --out OUT/<case>` does (the same
function, vfc_hil.runs.simulate.simulate_into), run in a worker process or on a Dask cluster,
so its run directory is one `simulate` would write and its config.yaml repeats it. Every case's
configuration is loaded before any runs: a key that does not exist stops the sweep before it
starts. What the cases give is gathered into one table (sweep.csv), a description (sweep.json)
and a figure (sweep.png); a case that stops, or cannot start, is a row with its outcome.

The modules, in the order a sweep uses them: cases (the grid's and the suite's), planning
(everything checked first), out_dir (an earlier sweep's directory, replaced), run (the command),
pool or dask_cluster (where the cases run; on Dask, cluster_info and cluster_versions say the
cluster before the cases, lost_workers a worker lost during them), worker (one case), progress,
then table, worst (the worst case and the median, per grid point across a suite), description
and figure (the sweep's files); shared holds what several of them use, interrupts what the pool
and Dask do on Ctrl-C.
"""
