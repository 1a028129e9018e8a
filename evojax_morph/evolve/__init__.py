"""The evolution of bodies, on the host in numpy: ``config`` (EvolveConfig) -> ``operators``
(initialisation, seeding, micro/macro mutation, breeding), ``selection`` (truncation,
tournament, aging) and ``diversity`` -> ``evolver`` (the ask/tell :class:`Evolver` over an
explicit ``EvolutionState``). Every random draw comes from an explicit numpy Generator."""
