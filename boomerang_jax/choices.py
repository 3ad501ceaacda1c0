"""The command line's choice lists that live in heavy modules, kept here so that
building the ``boomerang`` parser imports no optimiser or solver library (docs/speed.md,
Fast starts). The modules that use them import them from here."""

LOSSES = ("squared", "huber", "cauchy")  # `boomerang_jax.fit`'s track losses
SCREEN_KEPT = 3  # `boomerang_jax.fit`'s multi-start: the best screened starts fully fitted
STUDIES = ("redesign", "joint", "sweep", "robust")  # `boomerang_jax.studies.STUDIES`' keys
FIDELITIES = ("exact", "fast")  # `boomerang_jax.montecarlo.FIDELITIES`' keys
