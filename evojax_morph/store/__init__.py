"""The run directory, every file of it: ``rundir`` (the layout and what counts as a run),
``formats`` (CSV and JSON with one-line errors), ``lock``, ``run_config`` (config.json),
``generation`` (gen_GGG/), ``metrics`` (metrics.csv), ``summary`` (best vs the Ant),
``figures`` (the PNGs), ``checkpoint`` (the evolution state), ``carried`` (the rows kept survivors
continue from and the agents children inherit), ``max_wall`` (the last --max-wall stop),
``tensorboard`` (tb/) and ``archive`` (pack/unpack).
"""
