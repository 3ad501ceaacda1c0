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
short and long flights in a chunk wastes the short ones' work): for the time-accurate
model the expected time comes from a spin-averaged pilot run, for the averaged model
from the release's vertical speed. The chunk's batch axis is sharded over every device
JAX sees (`jax.sharding`: a one-axis mesh over the batch; the vmapped solve is jitted
with sharded inputs, so XLA partitions it), so the same call uses all GPUs of a host,
or of many hosts after ``jax.distributed.initialize()``.
"""

import math
import sys
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import Array, Float

from .simulate import SimulationOptions
from .throw import Throw, Wind
from .trajectory import STATUS, check_inputs, simulate
from .units import DEGREE
from .validation import DesignError, check_range


class Fixed(eqx.Module):
    """Always ``value``."""

    value: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def sample(self, key, n):
        return jnp.full((n,), self.value, dtype=float)

    @property
    def spread(self):
        return jnp.asarray(0.0)


class Normal(eqx.Module):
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


class Uniform(eqx.Module):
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


class TruncatedNormal(eqx.Module):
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


class ThrowScatter(eqx.Module):
    """How a thrower's throws scatter (SI: m/s, rad, m). ``None`` keeps the base
    throw's number; ``chi`` and ``spin`` are alternatives (``chi`` links spin to speed).
    The wind is ``wind_speed`` toward azimuth ``wind_toward``, uniform in height."""

    speed: object = None
    chi: object = None
    spin: object = None
    inclination: object = None
    elevation: object = None
    aim: object = None
    angle_of_attack: object = None
    release_height: object = None
    wind_speed: object = None
    wind_toward: object = None

    def __check_init__(self):
        if self.chi is not None and self.spin is not None:
            raise DesignError("scatter chi or spin, not both")

    def sample(self, key, n: int) -> dict:
        """``{name: (n,) array}`` of the scattered numbers (bit-identical for a key)."""
        keys = jax.random.split(key, len(NUMBERS))
        return {
            name: getattr(self, name).sample(k, n)
            for name, k in zip(NUMBERS, keys, strict=True)
            if getattr(self, name) is not None
        }

    def spreads(self) -> dict:
        """Standard deviation of each scattered number."""
        return {n: float(getattr(self, n).spread) for n in NUMBERS if getattr(self, n) is not None}


def realistic_scatter(throw: Throw, design) -> ThrowScatter:
    """A club thrower's scatter about ``throw``: speed 5% (1 sigma), spin ratio 0.05
    about the throw's own, inclination, elevation and aim 3 deg, release height 5 cm,
    and a breeze of 0-2 m/s from any direction. Why: Eqn 16's range of experience,
    70-80 deg, is a +-5 deg habit, which we read as about 3 deg for one person's
    repeatability, and the same for the other angles; speed and spin vary by a few
    percent between good throws."""
    radius = float(design.reference_quantities().radius)
    chi = float(throw.spin) * radius / float(throw.speed)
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
        throw = eqx.tree_at(lambda t: t.spin, throw, numbers["chi"] * throw.speed / radius)
    if "wind_speed" in numbers or "wind_toward" in numbers:
        v = base.wind.at(base.release_height)
        speed = numbers.get("wind_speed", jnp.hypot(v[0], v[1]))
        toward = numbers.get("wind_toward", jnp.arctan2(v[1], v[0]))
        wind = Wind(
            velocity=jnp.stack([speed * jnp.cos(toward), speed * jnp.sin(toward), 0.0 * speed])
        )
        throw = eqx.tree_at(lambda t: t.wind, throw, wind)
    return throw


OUTCOMES = ("catch_error", "flight_time", "max_distance", "max_height", "status")


def _outcomes(design, base, numbers, options):
    flight = simulate(design, throw_at(base, design, numbers), options)
    return {
        **{name: getattr(flight, name) for name in OUTCOMES},
        "end_position": flight.end_position,
    }


@eqx.filter_jit
def _fly(design, base, numbers, options):
    """Outcomes of a batch of sampled throws (one compile per batch shape and options)."""
    return jax.vmap(lambda x: _outcomes(design, base, x, options))(numbers)


class MonteCarloResult(eqx.Module):
    """Per-throw samples and outcomes (NumPy, in sample order) and run facts."""

    samples: dict
    outcomes: dict
    seconds: float
    devices: int
    model: str
    chunk: int


def _check_samples(samples: dict, n: int):
    for name, values in samples.items():
        values = np.asarray(values)
        bad = ~np.isfinite(values)
        if bad.any():
            raise DesignError(f"scatter gives non-finite {name} ({int(bad.sum())} of {n})")
    if "speed" in samples and np.any(np.asarray(samples["speed"]) <= 0):
        raise DesignError("scatter gives speed <= 0 m/s: narrow or truncate the speed distribution")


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
    docstring). Results are in sample order whatever the chunking and devices."""
    options = SimulationOptions(model="averaged") if options is None else options
    if n < 1 or chunk < 1:
        raise DesignError(f"n = {n} and chunk = {chunk} must be >= 1")
    check_inputs(design, base, options)
    samples = jax.tree_util.tree_map(np.asarray, scatter.sample(key, n))
    if not samples:
        raise DesignError("the scatter scatters nothing: give at least one distribution")
    _check_samples(samples, n)
    devices = jax.devices()
    mesh = Mesh(np.array(devices), ("batch",))
    sharded = NamedSharding(mesh, PartitionSpec("batch"))
    size = min(chunk, n)
    size = -(-size // len(devices)) * len(devices)  # a multiple of the device count

    start = time.perf_counter()
    if order:
        expected = _expected_flight_time(design, base, samples, options, size, progress)
        permutation = np.argsort(expected, kind="stable")
    else:
        permutation = np.arange(n)
    chunks = []
    n_chunks = -(-n // size)
    for c in range(n_chunks):
        index = permutation[c * size : (c + 1) * size]
        index = np.concatenate([index, np.repeat(index[-1:], size - index.shape[0])])
        numbers = {k: jax.device_put(v[index], sharded) for k, v in samples.items()}
        chunks.append(jax.tree_util.tree_map(np.asarray, _fly(design, base, numbers, options)))
        if progress:
            done = int(30 * (c + 1) / n_chunks)
            bar = "#" * done + "." * (30 - done)
            sys.stderr.write(f"\rmontecarlo [{bar}] chunk {c + 1}/{n_chunks}")
            sys.stderr.flush()
    if progress:
        sys.stderr.write("\n")
    flat = jax.tree_util.tree_map(lambda *x: np.concatenate(x)[:n], *chunks)
    outcomes = jax.tree_util.tree_map(lambda x: np.empty_like(x), flat)
    for k in outcomes:
        outcomes[k][permutation] = flat[k]
    return MonteCarloResult(
        samples=samples,
        outcomes=outcomes,
        seconds=time.perf_counter() - start,
        devices=len(devices),
        model=options.model,
        chunk=size,
    )


def _expected_flight_time(design, base, samples, options, size, progress):
    """A cheap predictor of each throw's flight time, to group similar flights."""
    if options.model == "averaged":
        speed = samples.get("speed", np.full(1, float(base.speed)))
        elevation = samples.get("elevation", np.full(1, float(base.elevation)))
        n = len(next(iter(samples.values())))
        return np.broadcast_to(speed * np.sin(elevation), (n,))
    # The time-accurate model: a spin-averaged pilot of the same throws (about 10x cheaper).
    pilot = SimulationOptions(model="averaged", t_max=options.t_max, catch=options.catch)
    n = len(next(iter(samples.values())))
    out = []
    for c in range(-(-n // size)):
        index = np.arange(c * size, (c + 1) * size).clip(max=n - 1)
        part = {k: v[index] for k, v in samples.items()}
        out.append(np.asarray(_fly(design, base, part, pilot)["flight_time"]))
    return np.concatenate(out)[:n]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054):
    """Wilson score interval of a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


def summarise(result: MonteCarloResult, catch_radius: float = 1.0, seed: int | None = None):
    """The summary numbers of a run (JSON-ready): catch probability with its Wilson
    95% interval, mean catch error, failed solves, throughput, outcome statistics."""
    out = result.outcomes
    n = out["catch_error"].shape[0]
    status = out["status"].astype(int)
    ok = status <= 2  # landed, caught, or airborne at t_max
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
        "model": result.model,
        "catch_radius_m": float(catch_radius),
        "catch_probability": successes / n,
        "catch_probability_ci": list(wilson_interval(successes, n)),
        "mean_catch_error_m": float(np.mean(out["catch_error"][ok])) if ok.any() else None,
        "failed_solves": int((~ok).sum()),
        "failures_by_status": {STATUS[s]: int((status == s).sum()) for s in np.unique(status[~ok])},
        "throws_per_second": n / result.seconds,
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
    times that number's standard deviation (metres per one-sigma change), ranked."""
    options = SimulationOptions(model="averaged") if options is None else options

    def error(numbers):
        return _outcomes(design, base, numbers, options)["catch_error"]

    grads = eqx.filter_jit(jax.vmap(jax.grad(error)))(samples)
    spreads = scatter.spreads()
    rows = []
    for name, g in grads.items():
        g = np.asarray(g)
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


def catch_errors(design, base, samples: dict, options):
    """Catch errors (m) of the sampled throws (vmapped; differentiable in the design and
    the base throw, for robust design with common random numbers)."""
    return jax.vmap(lambda x: _outcomes(design, base, x, options)["catch_error"])(samples)


def smooth_catch_probability(errors, radius: float = 1.0, width: float = 0.25):
    """Mean of ``sigmoid((radius - error) / width)``: a differentiable catch probability."""
    return jnp.mean(jax.nn.sigmoid((radius - errors) / width))


def cvar(errors, level: float = 0.8):
    """Conditional value at risk: the mean of the worst ``1 - level`` fraction of errors."""
    k = max(1, int(round((1 - level) * errors.shape[0])))
    return jnp.mean(jax.lax.top_k(errors, k)[0])


def write_outputs(result: MonteCarloResult, summary: dict, out) -> list:
    """``summary.json``, ``throws.csv`` (one row per throw: the sampled numbers, SI, and
    the outcomes), the landing-point scatter and the catch-error histogram."""
    from pathlib import Path

    from .plotting import save_figure, subplots, write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    o, samples = result.outcomes, result.samples
    columns = {k: samples[k] for k in NUMBERS if k in samples}
    columns.update({k: o[k] for k in ("catch_error", "flight_time", "max_distance", "max_height")})
    columns.update({f"end_{a}": o["end_position"][:, i] for i, a in enumerate("xyz")})
    columns["status"] = np.array([STATUS[int(s)] for s in o["status"]])
    names = list(columns)
    lines = [",".join(names)]
    for i in range(o["catch_error"].shape[0]):
        lines.append(",".join(str(columns[k][i]) if k == "status" else repr(float(columns[k][i]))
                              for k in names))  # fmt: skip
    (out / "throws.csv").write_text("\n".join(lines) + "\n")
    write_json(summary, out / "summary.json")

    radius = summary["catch_radius_m"]
    ok = o["status"] <= 2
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
    title = f"end points, {summary['n']} throws: P(catch) = {p:.3f} [{lo:.3f}, {hi:.3f}]"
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
