"""The evolution loop: ``evolution`` (the run: a generation's training, its files, the next
generation) over ``cohort`` (one generation's bodies), ``survivors`` (what the kept bodies and
the children carry), ``stopping`` (a stop between evaluation chunks, ``--max-wall``) and
``progress`` (what a run shows while it goes)."""
