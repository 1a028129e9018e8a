"""TD3 for one body in pure JAX; a population is ``jax.vmap`` over a leading body axis.

``config`` (TD3Config, free of JAX: the command line reads it) -> ``networks`` (actor, twin
critic, agent state) -> ``replay`` (device ring buffer, memory checks) -> ``losses`` ->
``state`` (TrainState, EvalHistory) -> ``sharding`` (the population over devices) -> ``learner``
(``Learner``: init / train_chunk / evaluate over networks built once; the jitted population
trainer). Beside them: ``fitness`` (the
selection rule read off an evaluation history, numpy or jax.numpy), ``rows`` (the TrainState
rows survivors and inheriting children carry), ``remap`` (an agent moved into a grown
template's layout) and ``pytrees`` (leaves named by their key paths). Importing the package
imports no JAX.
"""
