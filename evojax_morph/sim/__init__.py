"""The simulators, each running a task of ``tasks/`` on a body: ``env`` (the padded batch on
MJX, ``(pop, envs)``, what the learner trains on), ``cpu`` (the same task on one genome's own
MJCF in CPU MuJoCo: replay, rendering, tests) and ``brax_env`` (one genome's own MJCF on MJX
as a Brax ``Env``). ``_xla_cpu`` works around a deadlock of XLA:CPU."""
