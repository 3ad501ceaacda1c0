"""How a flight ended: `Status`, an integer code every `Trajectory` carries."""

import enum


class Status(enum.IntEnum):
    """How a flight ended. ``LANDED`` and ``CAUGHT`` are complete flights;
    ``AIRBORNE`` reached ``t_max``; the rest are failures. ``INVALID_THROW`` is never a
    flight's status: Monte-Carlo marks with it the sampled throws it did not fly."""

    LANDED = 0
    CAUGHT = 1
    AIRBORNE = 2
    MAX_STEPS = 3
    NON_FINITE = 4
    SOLVER_FAILED = 5
    SPIN_LOST = 6
    INVALID_THROW = 7

    @property
    def label(self) -> str:
        """The status in words, as the CLI and output files print it."""
        return _LABELS[self]


_LABELS = {
    Status.LANDED: "landed",
    Status.CAUGHT: "caught",
    Status.AIRBORNE: "airborne at t_max",
    Status.MAX_STEPS: "max steps reached",
    Status.NON_FINITE: "non-finite state",
    Status.SOLVER_FAILED: "solver failed",
    Status.SPIN_LOST: "spin lost",
    Status.INVALID_THROW: "invalid throw",
}


def complete(codes):
    """Elementwise: landed or caught (works on jax and NumPy arrays)."""
    return (codes == Status.LANDED) | (codes == Status.CAUGHT)


def normal_end(codes):
    """Elementwise: landed, caught, or airborne at t_max."""
    return complete(codes) | (codes == Status.AIRBORNE)
