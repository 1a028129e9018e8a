"""Looking at a run directory: ``query`` (a run as plain data) -> ``draw`` (that data as HTML,
SVG and PNG) and ``render`` (MuJoCo pictures; ``gl`` chooses the OpenGL backend, ``replay``
replays and checks a saved policy) -> ``report`` (one HTML page). ``experiment``: several runs
side by side (the paper's experiment's table and plot)."""
