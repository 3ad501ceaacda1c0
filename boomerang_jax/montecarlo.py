"""Monte-Carlo over scattered throws and winds: catch probability, outcome
distributions, sensitivities and robust objectives.

A `ThrowScatter` says how each throw number varies from one throw to the next
(`Normal`, `Uniform`, `TruncatedNormal` or `Fixed`, SI). The spin is scattered as the
spin ratio ``chi`` by default, so the spin follows the speed (Eqn 17's link,
``omega R = 0.85 V``); give a ``spin`` distribution instead to scatter it on its own.
Samples come from an explicit `jax.random` key: the same key gives bit-identical
samples and results.

`run` flies ``n`` throws in chunks of ``chunk`` (one compiled, vmapped solve per
chunk shape, so memory stays bounded whatever ``n``), ordered by expected flight time
first (a vmapped adaptive solve runs every member until its slowest lands, so mixing
short and long flights in a chunk wastes the short ones' work): the expected time
comes from a cheaper model's flights where the model names one
(`AbstractFlightModel.pilot`: the spin-averaged model for the time-accurate one), else
from the release's vertical speed. The chunk's batch axis is sharded over every device
JAX sees (`jax.sharding`: a one-axis mesh over the batch; the vmapped solve is jitted
with sharded inputs, so XLA partitions it), so the same call uses all GPUs of a host,
or of many hosts after ``jax.distributed.initialize()``. Each chunk is first flown with
the model's first-pass step limit (`first_pass`: a vmapped solve keeps every throw's
accepted steps in buffers as long as its step limit, and for the averaged model's
tens of steps the full limit's buffers cost more than the flights); the throws that
reach it are flown again at the full limit (``flown_again``), so a flight's outcomes are
the full limit's (``experiments/step_counts.py --one-pass`` checks it; docs/montecarlo.md).

Invalid throws. Every sampled throw must pass the same rules as a single `Throw`
(`boomerang_jax.throw.throw_violations`: each number in its range, inclination >=
|elevation|, not into the ground from zero height, the wind in range); a scatter that
straddles a rule's boundary gives some throws the thrower cannot make. Those are
*excluded*, not resampled (resampling would silently fly a truncated distribution
instead of the one asked for), and never flown: their outcomes are NaN, their status
``Status.INVALID_THROW`` ("invalid throw: <first rule broken>" in ``throws.csv``). The summary
counts them (``invalid_throws``, ``invalid_by_rule``); ``catch_probability`` and its
Wilson interval count an invalid throw as a miss (the denominator is all ``n`` sampled
throws: a throw that cannot be made is not a catch), and ``catch_probability_valid``
is the same over the valid throws only. Outcome statistics (mean catch error, the
percentiles, the landing point) are over the flown throws whose solve ended normally.
The robust objectives take a ``valid`` mask (`valid_throws`, traceable) with the same
rule. A scatter with no valid throw at all is an error.
"""

import abc
import dataclasses
import math
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import Array, Float

from .models import AbstractFlightModel
from .options import SimulationOptions
from .status import Status, normal_end
from .stored_programs import prefetch, stored
from .throw import (
    Throw,
    horizontal_wind,
    spin_from_tip_speed_ratio,
    throw_violations,
    tip_speed_ratio,
)
from .trajectory import check_inputs, simulate
from .units import DEGREE
from .validation import DesignError, check_range


class AbstractDistribution(eqx.Module):
    """A distribution of one throw number (SI): ``sample(key, n)`` draws ``(n,)``
    values, ``spread`` is its standard deviation (what `sensitivities` scales by)."""

    @abc.abstractmethod
    def sample(self, key, n: int) -> Float[Array, " n"]:
        """``n`` independent draws (bit-identical for a key)."""

    @property
    @abc.abstractmethod
    def spread(self) -> Float[Array, ""]:
        """Standard deviation."""


class Fixed(AbstractDistribution):
    """Always ``value``."""

    value: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def sample(self, key, n):
        return jnp.full((n,), self.value, dtype=float)

    @property
    def spread(self):
        return jnp.asarray(0.0)


class Normal(AbstractDistribution):
    """Normal with ``mean`` and standard deviation ``std``."""

    mean: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    std: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        check_range("normal.std", self.std, low=0.0, low_open=False)

    def sample(self, key, n):
        return self.mean + self.std * jax.random.normal(key, (n,), dtype=float)

    @property
    def spread(self):
        return self.std


class Uniform(AbstractDistribution):
    """Uniform on ``[low, high]``."""

    low: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    high: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        if float(self.high) < float(self.low):
            raise DesignError(f"uniform: high = {float(self.high)} < low = {float(self.low)}")

    def sample(self, key, n):
        return jax.random.uniform(key, (n,), dtype=float, minval=self.low, maxval=self.high)

    @property
    def spread(self):
        return (self.high - self.low) / math.sqrt(12.0)


class TruncatedNormal(AbstractDistribution):
    """Normal(``mean``, ``std``) restricted to ``[low, high]``."""

    mean: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    std: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    low: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    high: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        check_range("truncated_normal.std", self.std, low=0.0)
        if not float(self.low) < float(self.high):
            raise DesignError("truncated_normal: low < high is required")

    def sample(self, key, n):
        a, b = (self.low - self.mean) / self.std, (self.high - self.mean) / self.std
        return self.mean + self.std * jax.random.truncated_normal(key, a, b, (n,), dtype=float)

    @property
    def spread(self):
        return self.std


#: The throw numbers a scatter samples, in this order (each gets its own key).
NUMBERS = (
    "speed", "chi", "spin", "inclination", "elevation", "aim", "angle_of_attack",
    "release_height", "wind_speed", "wind_toward",
)  # fmt: skip


#: The unit of each sampled number and outcome in ``throws.csv``, and the SI value of
#: one of it (angles in degrees there; SI inside).
CSV_UNITS = {
    "speed": ("m/s", 1.0), "chi": ("1", 1.0), "spin": ("rad/s", 1.0),
    "inclination": ("deg", DEGREE), "elevation": ("deg", DEGREE), "aim": ("deg", DEGREE),
    "angle_of_attack": ("deg", DEGREE), "release_height": ("m", 1.0),
    "wind_speed": ("m/s", 1.0), "wind_toward": ("deg", DEGREE), "catch_error": ("m", 1.0),
    "flight_time": ("s", 1.0), "max_distance": ("m", 1.0), "max_height": ("m", 1.0),
    "end_x": ("m", 1.0), "end_y": ("m", 1.0), "end_z": ("m", 1.0),
}  # fmt: skip


def probability_text(p: float) -> str:
    """A probability for a plot title or a line of text: four decimals, or two
    significant figures below 0.001 (so that a small interval is not printed as 0)."""
    return "0" if p == 0 else f"{p:.4f}" if p >= 1e-3 else f"{p:.2g}"


class ThrowScatter(eqx.Module):
    """How a thrower's throws scatter (SI: m/s, rad, m). ``None`` keeps the base
    throw's number; ``chi`` and ``spin`` are alternatives (``chi`` links spin to speed).
    The wind is ``wind_speed`` toward azimuth ``wind_toward``, uniform in height."""

    speed: AbstractDistribution | None = None
    chi: AbstractDistribution | None = None
    spin: AbstractDistribution | None = None
    inclination: AbstractDistribution | None = None
    elevation: AbstractDistribution | None = None
    aim: AbstractDistribution | None = None
    angle_of_attack: AbstractDistribution | None = None
    release_height: AbstractDistribution | None = None
    wind_speed: AbstractDistribution | None = None
    wind_toward: AbstractDistribution | None = None

    def __check_init__(self):
        if self.chi is not None and self.spin is not None:
            raise DesignError("scatter chi or spin, not both")

    def sample(self, key, n: int) -> dict:
        """``{name: (n,) array}`` of the scattered numbers (bit-identical for a key; one
        compiled program per ``n``)."""
        return _sample(self, key, n)

    def spreads(self) -> dict:
        """Standard deviation of each scattered number (floats, computed in NumPy)."""
        concrete = jax.tree_util.tree_map(np.asarray, self)
        return {n: float(getattr(concrete, n).spread) for n in NUMBERS
                if getattr(self, n) is not None}  # fmt: skip


@stored
def _sample(scatter: ThrowScatter, key, n: int) -> dict:
    keys = jax.random.split(key, len(NUMBERS))
    return {
        name: getattr(scatter, name).sample(k, n)
        for name, k in zip(NUMBERS, keys, strict=True)
        if getattr(scatter, name) is not None
    }


def realistic_scatter(throw: Throw, design) -> ThrowScatter:
    """A club thrower's scatter about ``throw``: speed 5% (1 sigma), spin ratio 0.05
    about the throw's own, inclination, elevation and aim 3 deg, release height 5 cm,
    and a breeze of 0-2 m/s from any direction. Why: Eqn 16's range of experience,
    70-80 deg, is a +-5 deg habit, which we read as about 3 deg for one person's
    repeatability, and the same for the other angles; speed and spin vary by a few
    percent between good throws."""
    radius = float(design.reference_quantities().radius)
    chi = tip_speed_ratio(float(throw.spin), radius, float(throw.speed))
    return ThrowScatter(
        speed=Normal(throw.speed, 0.05 * throw.speed),
        chi=Normal(chi, 0.05),
        inclination=TruncatedNormal(throw.inclination, 3 * DEGREE, 0.0, 90 * DEGREE),
        elevation=Normal(throw.elevation, 3 * DEGREE),
        aim=Normal(throw.aim, 3 * DEGREE),
        release_height=TruncatedNormal(throw.release_height, 0.05, 0.0, 10.0),
        wind_speed=Uniform(0.0, 2.0),
        wind_toward=Uniform(0.0, 2 * np.pi),
    )


#: The scattered numbers that are `Throw` fields as they stand (SI).
THROW_FIELDS = (
    "speed", "inclination", "elevation", "aim", "angle_of_attack", "release_height", "spin",
)  # fmt: skip


def throw_at(base: Throw, design, numbers: dict) -> Throw:
    """``base`` with the given scattered numbers (one throw; traceable, vmappable)."""
    names = [n for n in THROW_FIELDS if n in numbers]
    if names:
        throw = eqx.tree_at(
            lambda t: tuple(getattr(t, n) for n in names), base, tuple(numbers[n] for n in names)
        )
    else:
        throw = base
    if "chi" in numbers:
        radius = design.reference_quantities().radius
        spin = spin_from_tip_speed_ratio(numbers["chi"], radius, throw.speed)
        throw = eqx.tree_at(lambda t: t.spin, throw, spin)
    if "wind_speed" in numbers or "wind_toward" in numbers:
        v = base.wind.at(base.release_height)
        speed = numbers.get("wind_speed", jnp.hypot(v[0], v[1]))
        toward = numbers.get("wind_toward", jnp.arctan2(v[1], v[0]))
        throw = eqx.tree_at(lambda t: t.wind, throw, horizontal_wind(speed, toward))
    return throw


def _sampled_throws(base: Throw, design, numbers: dict) -> Throw:
    """The sampled throws as one `Throw` whose leaves carry the batch axis."""
    return jax.vmap(lambda x: throw_at(base, design, x))(numbers)


def valid_throws(design, base: Throw, numbers: dict):
    """Boolean mask (batch shape) of the sampled throws that pass every rule of a single
    `Throw` (jnp only: traceable, for robust objectives whose base throw is traced)."""
    broken = throw_violations(_sampled_throws(base, design, numbers))
    return ~jnp.any(jnp.stack(list(broken.values())), axis=0)


@stored
def _violation_masks(design, base: Throw, numbers: dict) -> dict:
    return throw_violations(_sampled_throws(base, design, numbers))


def first_violations(design, base: Throw, numbers: dict) -> np.ndarray:
    """Per sampled throw (concrete numbers), the first rule it breaks, in the order a
    single `Throw` checks them, or ``""`` where it is valid (a NumPy string array)."""
    broken = jax.tree_util.tree_map(np.asarray, _violation_masks(design, base, numbers))
    first = np.full(np.shape(next(iter(broken.values()))), "", dtype=object)
    for rule, mask in broken.items():
        first[(first == "") & mask] = rule
    return first.astype(str)


#: Named Monte-Carlo fidelity presets: the `SimulationOptions` settings each replaces
#: (the same for both models). ``exact`` is the options as given (the defaults: 6
#: blade elements a blade, rtol = atol = 1e-6), for design work. ``fast`` is for
#: throughput: 3 elements a blade and rtol = atol = 1e-5, the cheapest setting that
#: ``experiments/averaged_cost.py`` priced (its cost and landing error:
#: docs/speed.md), applied to the time-accurate model too. What it costs in outcomes is
#: measured, not assumed:
#: ``python experiments/benchmark.py --mc-fidelity`` flies the same 10^4 throws with
#: both presets (catch probabilities with their Wilson intervals, mean catch error)
#: and times both (docs/montecarlo.md, Fidelity presets).
FIDELITIES = {
    "exact": {},
    "fast": dict(n_per_blade=3, rtol=1e-5, atol=1e-5),
}


def options_for(fidelity: str, options: SimulationOptions | None = None) -> SimulationOptions:
    """``options`` (default: the averaged model's) with the settings of the named
    fidelity preset (`FIDELITIES`); ``"exact"`` returns ``options`` itself."""
    if fidelity not in FIDELITIES:
        raise DesignError(f"fidelity = {fidelity!r}; allowed: {', '.join(FIDELITIES)}")
    options = SimulationOptions(model="averaged") if options is None else options
    settings = FIDELITIES[fidelity]
    return dataclasses.replace(options, **settings) if settings else options


OUTCOMES = ("catch_error", "flight_time", "max_distance", "max_height", "status")


def _outcomes(design, base, numbers, options):
    flight = simulate(design, throw_at(base, design, numbers), options)
    return {
        **{name: getattr(flight, name) for name in OUTCOMES},
        "end_position": flight.end_position,
    }


@stored
def _fly(design, base, numbers, options):
    """Outcomes of a batch of sampled throws (one compile per batch shape and options)."""
    return jax.vmap(lambda x: _outcomes(design, base, x, options))(numbers)


class MonteCarloResult(eqx.Module):
    """Per-throw samples and outcomes (NumPy, in sample order) and run facts.
    ``violation`` is, per throw, the first validity rule it breaks (``""``: valid); an
    invalid throw was not flown (NaN outcomes, status ``Status.INVALID_THROW``).
    ``flown_again``: throws that reached the first pass's step limit and were flown
    again at the full one (`first_pass`)."""

    samples: dict[str, np.ndarray]
    outcomes: dict[str, np.ndarray]
    seconds: float
    devices: int
    model: AbstractFlightModel
    chunk: int
    violation: np.ndarray
    flown_again: int = 0

    @property
    def valid(self) -> np.ndarray:
        """Boolean mask of the valid (flown) throws."""
        return self.violation == ""


def _check_samples(samples: dict, n: int):
    for name, values in samples.items():
        values = np.asarray(values)
        bad = ~np.isfinite(values)
        if bad.any():
            raise DesignError(f"scatter gives non-finite {name} ({int(bad.sum())} of {n})")


def _by_rule(violation: np.ndarray) -> dict:
    rules, counts = np.unique(violation[violation != ""], return_counts=True)
    return {str(r): int(c) for r, c in zip(rules, counts, strict=True)}


def run(
    design,
    base: Throw,
    scatter: ThrowScatter,
    n: int,
    key,
    options: SimulationOptions | None = None,
    chunk: int = 1024,
    order: bool = True,
    progress: bool = False,
) -> MonteCarloResult:
    """Fly ``n`` throws scattered by ``scatter`` about ``base`` (see the module
    docstring). Results are in sample order whatever the chunking and devices; the
    invalid samples are excluded before chunking and not flown."""
    options = SimulationOptions(model="averaged") if options is None else options
    if n < 1 or chunk < 1:
        raise DesignError(f"n = {n} and chunk = {chunk} must be >= 1")
    check_inputs(design, base, options)
    samples = jax.tree_util.tree_map(np.asarray, scatter.sample(key, n))
    if not samples:
        raise DesignError("the scatter scatters nothing: give at least one distribution")
    _check_samples(samples, n)
    violation = first_violations(design, base, samples)
    flown = np.flatnonzero(violation == "")  # the valid samples, in sample order
    m = flown.shape[0]
    if m == 0:
        rules = ", ".join(f"{r} ({c})" for r, c in _by_rule(violation).items())
        raise DesignError(f"the scatter gives no valid throw in {n}: {rules}; narrow it")
    valid_samples = {k: v[flown] for k, v in samples.items()}
    devices = jax.devices()
    size = _padded_size(min(chunk, m))

    start = time.perf_counter()
    first = first_pass(options)
    if order:
        expected = _expected_flight_time(design, base, valid_samples, options, size, progress)
        permutation = flown[np.argsort(expected, kind="stable")]
    else:
        permutation = flown
    flat = _fly_in_chunks(design, base, samples, permutation, size, first, progress)
    # The throws that reached the first pass's step limit, flown again at the full one.
    again = np.flatnonzero(flat["status"] == Status.MAX_STEPS) if first is not options else []
    if len(again):
        # In chunks of the same size: the full limit's program for that shape is the
        # one kept from earlier runs (`boomerang_jax.stored_programs`).
        redo = _fly_in_chunks(design, base, samples, permutation[again], size, options,
                              progress, label="again")  # fmt: skip
        for k, v in redo.items():
            flat[k][again] = v
    outcomes = {}
    for k, v in flat.items():
        fill = np.nan if np.issubdtype(v.dtype, np.inexact) else Status.INVALID_THROW
        outcomes[k] = np.full((n,) + v.shape[1:], fill, dtype=v.dtype)
        outcomes[k][permutation] = v
    return MonteCarloResult(
        samples=samples,
        outcomes=outcomes,
        seconds=time.perf_counter() - start,
        devices=len(devices),
        model=options.model,
        chunk=size,
        violation=violation,
        flown_again=len(again),
    )


def first_pass(options: SimulationOptions) -> SimulationOptions:
    """``options`` with the model's first-pass step limit
    (`boomerang_jax.models.SolverDefaults.first_pass_steps`) where that is below
    ``options.steps_limit``, else ``options`` itself.

    A vmapped solve keeps every throw's accepted steps in buffers as long as the step
    limit, and their fill and read cost as much as the flight where the limit is far
    above the steps a flight takes. A flight that ends below the first-pass limit is
    the same flight as at the full limit; `run` flies those that reach it again."""
    limit = options.model.defaults.first_pass_steps
    if limit is None or limit >= options.steps_limit:
        return options
    return dataclasses.replace(options, max_steps=limit)


def _fly_in_chunks(design, base, samples, order, size, options, progress, label="chunk"):
    """Outcomes of the throws ``samples[order]`` (in that order), flown in chunks of
    ``size`` (the last one padded)."""
    chunks = []
    n_chunks = -(-len(order) // size)
    for c in range(n_chunks):
        index = order[c * size : (c + 1) * size]
        numbers = _on_devices({k: v[index] for k, v in samples.items()}, size)
        chunks.append(jax.tree_util.tree_map(np.asarray, _fly(design, base, numbers, options)))
        if progress:
            done = int(30 * (c + 1) / n_chunks)
            bar = "#" * done + "." * (30 - done)
            sys.stderr.write(f"\rmontecarlo [{bar}] {label} {c + 1}/{n_chunks}")
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    return jax.tree_util.tree_map(lambda *x: np.concatenate(x)[: len(order)], *chunks)


def _padded_size(size: int) -> int:
    """``size`` rounded up to a multiple of the device count."""
    count = len(jax.devices())
    return -(-size // count) * count


def _batch_sharding() -> NamedSharding:
    """The first axis split over every device (a one-axis mesh)."""
    return NamedSharding(Mesh(np.array(jax.devices()), ("batch",)), PartitionSpec("batch"))


def _on_devices(numbers: dict, size: int) -> dict:
    """Batch arrays padded to ``size`` rows (a multiple of the device count) by
    repeating the last row, and sharded along that axis over every device (one device:
    placed on it)."""
    n = len(next(iter(numbers.values())))
    index = np.arange(size).clip(max=n - 1)
    sharding = _batch_sharding()
    return {k: jax.device_put(np.asarray(v)[index], sharding) for k, v in numbers.items()}


def _expected_flight_time(design, base, samples, options, size, progress):
    """A cheap predictor of each throw's flight time, to group similar flights."""
    pilot = options.model.pilot
    if pilot is None:
        speed = samples.get("speed", np.full(1, float(base.speed)))
        elevation = samples.get("elevation", np.full(1, float(base.elevation)))
        n = len(next(iter(samples.values())))
        return np.broadcast_to(speed * np.sin(elevation), (n,))
    # A cheaper model's flights of the same throws.
    # The pilot flies at the run's element count and tolerances (a fast preset's pilot is
    # fast too; at the defaults, the defaults).
    pilot = first_pass(SimulationOptions(
        model=pilot, t_max=options.t_max, catch=options.catch,
        n_per_blade=options.n_per_blade, rtol=options.rtol, atol=options.atol,
    ))  # fmt: skip
    n = len(next(iter(samples.values())))
    return _fly_in_chunks(design, base, samples, np.arange(n), size, pilot, False)["flight_time"]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054):
    """Wilson score interval of a binomial proportion (95% by default).

    Each bound ``c -+ h`` (centre ``c``, half-width ``h``) is computed as
    ``(c^2 - h^2) / (c + h)``, with ``c^2 - h^2 = p^2 / (1 + z^2 / n)`` (and the same
    for ``1 - p`` above), so that no cancellation leaves rounding error where a bound is
    0 or 1: no successes gives exactly 0, all successes exactly 1."""
    if n == 0:
        return (0.0, 1.0)

    def lower(p):
        denominator = 1 + z * z / n
        centre = (p + z * z / (2 * n)) / denominator
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
        return p * p / denominator / (centre + half)

    p = successes / n
    return (lower(p), 1.0 - lower(1.0 - p))


def summarise(result: MonteCarloResult, catch_radius: float = 1.0, seed: int | None = None):
    """The summary numbers of a run (JSON-ready): catch probability with its Wilson
    95% interval over all ``n`` sampled throws (an invalid throw is a miss) and over the
    valid throws only, the invalid throws by rule, mean catch error, failed solves,
    throughput (flown throws per second), outcome statistics. Every outcome statistic
    (``mean_catch_error_m``, ``*_m``/``*_s`` percentiles, landing point) is over the
    flown throws whose solve ended normally (landed, caught, airborne at t_max)."""
    out = result.outcomes
    n = out["catch_error"].shape[0]
    valid = result.valid
    n_valid = int(valid.sum())
    status = out["status"].astype(int)
    ok = valid & normal_end(status)
    caught = ok & (out["catch_error"] <= catch_radius)
    successes = int(caught.sum())

    def stats(x):
        x = x[ok]
        if x.size == 0:
            return None
        q = np.percentile(x, [5, 50, 95])
        return {"mean": float(x.mean()), "std": float(x.std()), "p5": q[0], "p50": q[1],
                "p95": q[2]}  # fmt: skip

    landing = out["end_position"][ok][:, :2]
    return {
        "n": int(n),
        "seed": seed,
        "model": result.model.name,
        "catch_radius_m": float(catch_radius),
        "catch_probability": successes / n,
        "catch_probability_ci": list(wilson_interval(successes, n)),
        "invalid_throws": int(n - n_valid),
        "invalid_by_rule": _by_rule(result.violation),
        "valid_throws": n_valid,
        "catch_probability_valid": successes / n_valid if n_valid else None,
        "catch_probability_valid_ci": list(wilson_interval(successes, n_valid)),
        "mean_catch_error_m": float(np.mean(out["catch_error"][ok])) if ok.any() else None,
        "failed_solves": int((valid & ~ok).sum()),
        "flown_again_at_full_step_limit": result.flown_again,
        "failures_by_status": {
            Status(s).label: int((status[valid] == s).sum()) for s in np.unique(status[valid & ~ok])
        },
        "throws_per_second": n_valid / result.seconds,
        "seconds": result.seconds,
        "devices": result.devices,
        "chunk": result.chunk,
        "catch_error_m": stats(out["catch_error"]),
        "flight_time_s": stats(out["flight_time"]),
        "max_distance_m": stats(out["max_distance"]),
        "max_height_m": stats(out["max_height"]),
        "landing_point_mean_m": landing.mean(axis=0).tolist() if ok.any() else None,
        "landing_point_std_m": landing.std(axis=0).tolist() if ok.any() else None,
    }


# -- sensitivities and robust objectives ------------------------------------------------------
def sensitivities(design, base, scatter, samples: dict, options=None):
    """Which throw number moves the catch error most: the gradient of the catch error
    w.r.t. each scattered number, averaged over ``samples`` (vmapped reverse mode),
    times that number's standard deviation (metres per one-sigma change), ranked.
    Invalid samples (`first_violations`) are left out: they are not throws."""
    options = SimulationOptions(model="averaged") if options is None else options
    keep = first_violations(design, base, samples) == ""
    samples = {k: np.asarray(v)[keep] for k, v in samples.items()}
    n = int(keep.sum())
    if n == 0:
        raise DesignError("sensitivities: none of the samples is a valid throw")
    numbers = _on_devices(samples, _padded_size(n))
    grads = _catch_error_gradients(design, base, numbers, options)
    spreads = scatter.spreads()
    rows = []
    for name, g in grads.items():
        g = np.asarray(g)[:n]
        g = g[np.isfinite(g)]
        mean = float(g.mean()) if g.size else float("nan")
        mean_abs = float(np.abs(g).mean()) if g.size else float("nan")
        rows.append(
            {
                "number": name,
                "mean_gradient": mean,
                "mean_abs_gradient": mean_abs,
                "std": spreads[name],
                "metres_per_sigma": mean_abs * spreads[name],
            }
        )
    return sorted(rows, key=lambda r: -r["metres_per_sigma"])


def prefetch_sensitivities(design, base, scatter, k: int, options=None) -> bool:
    """Start loading the compiled program of `sensitivities` at ``k`` valid samples of
    ``scatter`` in the background (`boomerang_jax.stored_programs.prefetch`), e.g. before
    `run`, whose flights then run beside the load. Returns whether a load started (the
    store on and the program stored by an earlier run); the results never depend on it."""
    options = SimulationOptions(model="averaged") if options is None else options
    shape = jax.ShapeDtypeStruct((_padded_size(k),), np.float64, sharding=_batch_sharding())
    numbers = {n: shape for n in NUMBERS if getattr(scatter, n) is not None}
    return prefetch(_catch_error_gradients, design, base, numbers, options)


@stored
def _catch_error_gradients(design, base, samples, options):
    """Each sampled throw's gradient of its catch error w.r.t. its scattered numbers."""

    def error(numbers):
        return _outcomes(design, base, numbers, options)["catch_error"]

    return jax.vmap(jax.grad(error))(samples)


def catch_errors(design, base, samples: dict, options):
    """Catch errors (m) of the sampled throws (vmapped; differentiable in the design and
    the base throw, for robust design with common random numbers). Every sample is
    flown as given, valid or not (the base throw may be traced, so nothing can be
    dropped): weigh the errors with `valid_throws`, e.g. through the ``valid`` argument
    of `smooth_catch_probability` and `cvar`."""
    return jax.vmap(lambda x: _outcomes(design, base, x, options)["catch_error"])(samples)


def smooth_catch_probability(errors, radius: float = 1.0, width: float = 0.25, valid=None):
    """Mean of ``sigmoid((radius - error) / width)``: a differentiable catch probability.
    With a ``valid`` mask (`valid_throws`), an invalid throw is a miss and still counts
    in the denominator, as in `summarise`'s ``catch_probability``."""
    p = jax.nn.sigmoid((radius - errors) / width)
    if valid is not None:
        p = jnp.where(valid, p, 0.0)
    return jnp.mean(p)


def cvar(errors, level: float = 0.8, valid=None):
    """Conditional value at risk: the mean of the worst ``1 - level`` fraction of errors.
    With a ``valid`` mask (`valid_throws`), an invalid throw counts as the worst valid
    error (never better than a valid one, and no infinities in the gradient)."""
    if valid is not None:
        worst = jnp.max(jnp.where(valid, errors, -jnp.inf))
        errors = jnp.where(valid, errors, worst)
    k = max(1, int(round((1 - level) * errors.shape[0])))
    return jnp.mean(jax.lax.top_k(errors, k)[0])


def write_outputs(result: MonteCarloResult, summary: dict, out) -> list:
    """``summary.json``, ``throws.csv`` (one row per throw: the sampled numbers and the
    outcomes, each column headed with its unit, `CSV_UNITS`: angles in degrees, the
    rest SI; an invalid throw's outcomes are ``nan`` and its status "invalid throw:
    <rule>"), the landing-point scatter and the catch-error histogram."""
    from pathlib import Path

    from .outputs import atomic_write_text
    from .plotting import save_figure, subplots, write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    o, samples = result.outcomes, result.samples
    columns = {k: samples[k] for k in NUMBERS if k in samples}
    columns.update({k: o[k] for k in ("catch_error", "flight_time", "max_distance", "max_height")})
    columns.update({f"end_{a}": o["end_position"][:, i] for i, a in enumerate("xyz")})
    columns["status"] = np.array(
        [
            Status(int(s)).label if rule == "" else f"invalid throw: {rule}"
            for s, rule in zip(o["status"], result.violation, strict=True)
        ]
    )
    names = list(columns)
    scale = {k: CSV_UNITS[k][1] for k in names if k != "status"}
    lines = [",".join(f"{k} [{CSV_UNITS[k][0]}]" if k in scale else k for k in names)]
    for i in range(o["catch_error"].shape[0]):
        row = (str(columns[k][i]) if k == "status" else repr(float(columns[k][i]) / scale[k])
               for k in names)  # fmt: skip
        lines.append(",".join(row))
    atomic_write_text(out / "throws.csv", "\n".join(lines) + "\n")
    write_json(summary, out / "summary.json")

    radius = summary["catch_radius_m"]
    ok = result.valid & normal_end(o["status"])
    caught = ok & (o["catch_error"] <= radius)
    fig, ax = subplots(figsize=(6.4, 5.6))
    end = o["end_position"]
    ax.scatter(end[ok & ~caught, 0], end[ok & ~caught, 1], s=4, alpha=0.4, label="not caught")
    ax.scatter(end[caught, 0], end[caught, 1], s=6, color="tab:green", label="caught")
    circle = np.linspace(0, 2 * np.pi, 100)
    ax.plot(radius * np.cos(circle), radius * np.sin(circle), "k-", lw=1, label=f"{radius:g} m")
    ax.plot([0], [0], "k*", markersize=10, label="thrower")
    lo, hi = summary["catch_probability_ci"]
    p = summary["catch_probability"]
    title = (f"end points, {summary['n']} throws: P(catch) = {probability_text(p)} "
             f"[95% CI {probability_text(lo)}, {probability_text(hi)}]")  # fmt: skip
    if summary.get("invalid_throws"):
        title += f"\n({summary['invalid_throws']} invalid, not flown, counted as misses)"
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title=title)
    ax.legend(fontsize=8)
    save_figure(fig, out / "landing_points.png")

    fig, ax = subplots(figsize=(6.4, 4.2))
    errors = o["catch_error"][ok]
    ax.hist(errors, bins=60, color="tab:blue")
    ax.axvline(radius, color="k", ls="--", label=f"catch radius {radius:g} m")
    ax.set(xlabel="catch error (m)", ylabel="throws", title=f"catch error ({result.model})")
    ax.legend(fontsize=8)
    save_figure(fig, out / "catch_error.png")
    return [out / "summary.json", out / "throws.csv", out / "landing_points.png",
            out / "catch_error.png"]  # fmt: skip
