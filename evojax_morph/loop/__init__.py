"""The evolution loop: ``evolution`` (the run: a generation's training, its files, the next
generation) over ``cohort`` (one generation's bodies), ``survivors`` (what the kept bodies and
the children carry), ``stopping`` (what a ``--max-wall`` stop leaves and says; the stop signal is ``evojax_morph.stop``) and
``progress`` (what a run shows while it goes)."""
