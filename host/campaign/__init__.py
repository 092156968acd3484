"""Campaigns: many embedded runs of one sequence over grid axes, Monte Carlo samples and seeds, run on Dask.

    spec = load_campaign("examples/campaigns/tension-step-grid.toml")   # FileError "path:line: ..."
    points = spec.points()                                              # every resolved run, with its key
    execute(spec, points, out_dir, workers=2)                           # DIR/runs/<key>/, results.parquet
"""
