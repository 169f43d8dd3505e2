"""``drivectl sweep``: one config (or several) against a fleet of drawn motors.

``spec`` reads the sweep's YAML into a plan of runs, ``population`` draws the motors,
``worker`` runs one batch of the plan in-process (the simulator of ``drivectl sim``),
``execute`` spreads the batches over a local process pool or a Dask cluster, ``store``
appends the rows as they come (and tells a rerun what is done), ``summary`` and
``plots`` say what the table shows.
"""
