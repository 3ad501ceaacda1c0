"""Design studies: the paper's redesign as an optimisation, a joint throw + design
search, a vmapped sweep of two design numbers and a robust redesign for a thrower's
scatter. Each is a ``boomerang optimize --study NAME`` verb (`STUDIES`) and writes PNGs,
a JSON of numbers and (for the optimisations) the optimised design as a design file,
with the ``boomerang simulate`` command that reproduces its flight.

Every optimisation here runs on the spin-averaged model (tens of steps per flight, so
hundreds of gradient iterations take seconds) from the best of a seeded random screen
of the box (a vmapped batch: the catch-error landscape has many basins, most of them
flights that crash near the thrower), and then checks the result with the
time-accurate model.

One module a study (`redesign`, `joint`, `sweep`, `robust`, each with a function of
the same name) and `common`, what they share: the optimiser stages and their iteration
counts, the hand throw and study 1's design space, the screen, a flight's numbers and
its ``boomerang simulate`` command, the plots and the terminal report.
"""

from . import joint, redesign, robust, sweep
from .common import CATCH_HEIGHT as CATCH_HEIGHT
from .common import MIN_ITERATIONS as MIN_ITERATIONS
from .common import MODELS as MODELS
from .common import STAGES as STAGES
from .common import Stage as Stage
from .common import derived_mass as derived_mass
from .common import flight_numbers as flight_numbers
from .common import hand_throw as hand_throw
from .common import parse_stage_iterations as parse_stage_iterations
from .common import redesign_space as redesign_space
from .common import report as report
from .common import resolve_iterations as resolve_iterations
from .common import returning_flight as returning_flight
from .common import screen as screen
from .common import simulate_command as simulate_command

#: ``boomerang optimize --study NAME``: each study's function, by name.
STUDIES = {
    "redesign": redesign.redesign,
    "joint": joint.joint,
    "sweep": sweep.sweep,
    "robust": robust.robust,
}
