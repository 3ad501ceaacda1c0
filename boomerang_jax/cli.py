"""The ``boomerang`` command line.

``boomerang theory``: a design's mass properties and the paper's Sec. VII-VIII numbers.
``boomerang simulate``: one flight, with any flight model (``--model``); optionally its
synthetic track (``--track-csv``).
``boomerang fit``: design and release numbers fitted to a track (`boomerang_jax.fit`).
``boomerang optimize``: a design study (`boomerang_jax.studies`).
``boomerang montecarlo``: catch probability over scattered throws.
Bad input prints one line naming the field and the allowed range, and exits with 2.
"""

import argparse
import sys

from . import jsonio


def _theory(args) -> int:
    from .design_io import load_design
    from .summary import theory_summary
    from .units import DEGREE, INCH

    design = load_design(args.design, args.coefficient_set)
    result = theory_summary(design, args.theta_deg * DEGREE, args.chi)
    if args.json:
        print(jsonio.dumps(result, indent=2))
        return 0

    def degrees(value):
        return "none" if value is None else f"{value:.4g} deg"

    inertia = result["inertia_kg_m2"]
    rows = [
        ("design", result["design"]),
        ("mass properties", result["mass_source"]),
        ("mass", f"{result['mass_kg']:.4g} kg"),
        ("centre of mass", "(" + ", ".join(f"{x:.4g}" for x in result["cg_m"]) + ") m"),
        ("I11, I22, I33", ", ".join(f"{inertia[i][i]:.4g}" for i in range(3)) + " kg m^2"),
        (
            f"R_p (Eqn 63, theta = {args.theta_deg:g} deg)",
            f"{result['flight_path_radius_m']:.4g} m"
            f" = {result['flight_path_radius_m'] / INCH:.0f} in",
        ),
        (f"R_p (Eqn 67, chi = {args.chi:g})", f"{result['flight_path_radius_chi_m']:.4g} m"),
        (
            "R_p with the real I33 (Eqns 14, 59)",
            f"{result['flight_path_radius_gyroscopic_m']:.4g} m",
        ),
        ("equilibrium inclination (Eqn 64)", degrees(result["equilibrium_inclination_deg"])),
        ("chi_min (Eqn 65)", f"{result['chi_min']:.4f}"),
        (
            "C_L bar, C_M bar at alpha = 0 (Eqns 44, 57)",
            f"{result['cl_bar']:.4f}, {result['cm_bar']:.4f}",
        ),
        (
            "  same, planform blade elements",
            f"{result['cl_bar_planform']:.4f}, {result['cm_bar_planform']:.4f}",
        ),
        ("trim ratio C_M/C_L (Eqn 68)", f"{result['trim_ratio']:.4f}"),
        (
            "trim alpha (Eqns 44, 57)",
            degrees(result["trim_alpha_deg"])
            + ("" if result["trim_exists"] else " (no trim with C_L > 0 and |alpha| <= 20 deg)"),
        ),
        ("  same, planform blade elements", degrees(result["trim_alpha_planform_deg"])),
        (
            "dynamically stable (Eqn 69)",
            f"{result['stable']} (d(C_M/C_L)/d alpha = {result['stability_slope_per_rad']:.4f} /rad"
            + (" at trim)" if result["trim_exists"] else " at alpha = 0)"),
        ),
    ]
    width = max(len(name) for name, _ in rows)
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    return 0


def _model_from_args(args):
    """The flight model of ``--model`` with ``--inflow``, ``--pitching-moment``,
    ``--stall`` and ``--reversed-flow``."""
    from .models import MODELS
    from .validation import DesignError

    kwargs = dict(inflow=args.inflow, pitching_moment=args.pitching_moment)
    if args.reversed_flow is not None and not args.stall:
        raise DesignError(f"--reversed-flow {args.reversed_flow} needs --stall")
    if args.stall:
        kwargs["stall"] = True
        if args.reversed_flow is not None:
            kwargs["reversed_flow"] = args.reversed_flow
    return MODELS[args.model](**kwargs)


def _throw_from_args(args, design):
    """The `Throw` of the throw options (`_add_throw_arguments`)."""
    from .throw import Throw, horizontal_wind
    from .units import DEGREE, MPH
    from .validation import DesignError

    for flag, value in (("--speed-mph", args.speed_mph), ("--speed", args.speed)):
        if value is not None and not value > 0:
            raise DesignError(f"{flag} = {value:g}; the release speed must be > 0")
    for flag, value in (("--wind-mph", args.wind_mph), ("--wind", args.wind)):
        if value is not None and not value >= 0:
            raise DesignError(
                f"{flag} = {value:g}; the wind speed must be >= 0 (--wind-toward-deg sets "
                "where it blows)"
            )
    if args.speed is not None:
        speed = args.speed
    else:
        speed = (60.0 if args.speed_mph is None else args.speed_mph) * MPH
    if args.wind is not None:
        wind = args.wind
    else:
        wind = (5.0 if args.wind_mph is None else args.wind_mph) * MPH
    if args.chi is not None and args.spin_rad_s is not None:
        raise DesignError("give --spin-rad-s or --chi, not both")
    if args.chi is not None:
        spin = args.chi * speed / float(design.reference_quantities().radius)
    else:
        spin = 88.0 if args.spin_rad_s is None else args.spin_rad_s
    return Throw(
        speed=speed,
        spin=spin,
        inclination=args.inclination_deg * DEGREE,
        elevation=args.elevation_deg * DEGREE,
        aim=args.aim_deg * DEGREE,
        angle_of_attack=args.angle_of_attack_deg * DEGREE,
        release_height=args.release_height_m,
        release_phase=args.release_phase_deg * DEGREE,
        wind=horizontal_wind(wind, args.wind_toward_deg * DEGREE),
        handedness=design.handedness,
    )


def _air_and_gravity(args) -> dict:
    """The ``SimulationOptions`` numbers of ``--air-density`` and ``--gravity``."""
    return {"air_density": args.air_density, "gravity": args.gravity}


def _throw_record(throw) -> dict:
    """The throw actually flown, in the units of the command's options (SI speeds)."""
    import numpy as np

    from .units import DEGREE

    return {
        "speed_m_s": float(throw.speed),
        "spin_rad_s": float(throw.spin),
        "inclination_deg": float(throw.inclination) / DEGREE,
        "elevation_deg": float(throw.elevation) / DEGREE,
        "aim_deg": float(throw.aim) / DEGREE,
        "angle_of_attack_deg": float(throw.angle_of_attack) / DEGREE,
        "release_height_m": float(throw.release_height),
        "release_phase_deg": float(throw.release_phase) / DEGREE,
        "wind_m_s": np.asarray(throw.wind.velocity).tolist(),
        "handedness": "right" if throw.handedness > 0 else "left",
    }


def _throw_line(record: dict) -> str:
    """One line of `_throw_record`."""
    from .units import MPH

    r = record
    wind = sum(w * w for w in r["wind_m_s"]) ** 0.5
    return (
        f"{r['speed_m_s']:.3g} m/s ({r['speed_m_s'] / MPH:.3g} mph), spin "
        f"{r['spin_rad_s']:.4g} rad/s, inclination {r['inclination_deg']:.4g} deg, elevation "
        f"{r['elevation_deg']:.4g} deg, aim {r['aim_deg']:.4g} deg, angle of attack "
        f"{r['angle_of_attack_deg']:.4g} deg, from {r['release_height_m']:.3g} m, wind "
        f"{wind:.3g} m/s, {r['handedness']}-handed"
    )


def _add_throw_arguments(parser, release_height: float = 0.0):
    """The throw options shared by `simulate`, `fit` and `montecarlo` (defaults: Fig.
    42), and the air and gravity."""
    from .units import SEA_LEVEL_AIR_DENSITY, STANDARD_GRAVITY

    parser.add_argument("--design", default="vassberg_v", help="TOML file or built-in name")
    parser.add_argument("--coefficient-set", default=None, help="airfoil set, e.g. 2d or 3d")
    speed = parser.add_mutually_exclusive_group()
    speed.add_argument(
        "--speed-mph", type=float, default=None, help="release speed (mph; default 60)"
    )
    speed.add_argument("--speed", type=float, default=None, help="release speed (m/s)")
    spin = parser.add_mutually_exclusive_group()
    spin.add_argument("--spin-rad-s", type=float, default=None, help="spin rate (default 88)")
    spin.add_argument("--chi", type=float, default=None, help="tip-speed ratio instead of spin")
    parser.add_argument("--inclination-deg", type=float, default=75.0, help="theta_0 (deg)")
    parser.add_argument("--elevation-deg", type=float, default=30.0, help="velocity elevation")
    parser.add_argument("--aim-deg", type=float, default=90.0, help="azimuth from +X toward +Y")
    wind = parser.add_mutually_exclusive_group()
    wind.add_argument("--wind-mph", type=float, default=None, help="wind speed (mph; default 5)")
    wind.add_argument("--wind", type=float, default=None, help="wind speed (m/s)")
    parser.add_argument("--wind-toward-deg", type=float, default=0.0, help="wind blows toward")
    parser.add_argument(
        "--angle-of-attack-deg", type=float, default=0.0, help="disk tilted back from the velocity"
    )
    parser.add_argument(
        "--release-height-m", type=float, default=release_height, help="CG height at release"
    )
    parser.add_argument(
        "--release-phase-deg", type=float, default=0.0,
        help="blade 1's angle from the velocity in the rotation plane at release (deg)",
    )  # fmt: skip
    parser.add_argument(
        "--air-density", type=float, default=SEA_LEVEL_AIR_DENSITY,
        help=f"air density (kg/m^3; default {SEA_LEVEL_AIR_DENSITY:g}, sea level)",
    )  # fmt: skip
    parser.add_argument(
        "--gravity", type=float, default=STANDARD_GRAVITY,
        help=f"gravitational acceleration (m/s^2; default {STANDARD_GRAVITY:g})",
    )  # fmt: skip


def _montecarlo(args) -> int:
    import jax

    from . import montecarlo as mc
    from .design_io import load_design
    from .options import SimulationOptions
    from .validation import DesignError

    if args.n < 1:
        raise DesignError(f"--n = {args.n}; must be >= 1")
    if not args.catch_radius_m > 0:
        raise DesignError(f"--catch-radius-m = {args.catch_radius_m}; must be > 0")
    design = load_design(args.design, args.coefficient_set)
    throw = _throw_from_args(args, design)
    scatter = mc.realistic_scatter(throw, design)
    options = SimulationOptions(model=_model_from_args(args), **_air_and_gravity(args))
    result = mc.run(
        design, throw, scatter, args.n, jax.random.key(args.seed), options,
        chunk=args.chunk, progress=not args.quiet,
    )  # fmt: skip
    summary = mc.summarise(result, args.catch_radius_m, args.seed)
    if args.sensitivity_samples > 0:
        # The first k valid throws (invalid ones are not throws: they have no gradient).
        k = min(int(result.valid.sum()), args.sensitivity_samples)
        subset = jax.tree_util.tree_map(lambda x: x[result.valid][:k], result.samples)
        summary["sensitivities"] = mc.sensitivities(design, throw, scatter, subset, options)
    summary["design"] = design.name
    summary["throw"] = _throw_record(throw)
    summary["inflow"] = args.inflow
    summary["scatter"] = {"kind": "realistic_scatter", "std_si": scatter.spreads()}
    paths = mc.write_outputs(result, summary, args.out)
    if args.json:
        print(jsonio.dumps(summary, indent=2))
    else:
        lo, hi = summary["catch_probability_ci"]
        print(f"{args.n} throws ({args.model}, inflow {args.inflow}, {summary['devices']} "
              f"device(s)) of {design.name}")  # fmt: skip
        print(
            f"catch probability (error < {args.catch_radius_m:g} m): "
            f"{summary['catch_probability']:.4f}  [95% CI {lo:.4f}, {hi:.4f}]"
        )
        if summary["invalid_throws"]:
            rules = ", ".join(f"{r} ({c})" for r, c in summary["invalid_by_rule"].items())
            p_valid = summary["catch_probability_valid"]
            print(f"invalid throws {summary['invalid_throws']} of {args.n}, not flown and "
                  f"counted as misses: {rules}; catch probability of the valid throws "
                  f"{p_valid:.4f}")  # fmt: skip
        print(f"mean catch error {summary['mean_catch_error_m']:.2f} m; "
              f"failed solves {summary['failed_solves']}; "
              f"{summary['throws_per_second']:.0f} throws/s")  # fmt: skip
        top = summary.get("sensitivities", [])[:3]
        if top:
            ranked = ", ".join(f"{r['number']} ({r['metres_per_sigma']:.2f} m/sigma)" for r in top)
            print(f"moves the catch error most: {ranked}")
        print(f"written: {', '.join(str(p) for p in paths)}")
    return 0


def _flight_warnings(flight, options) -> list[str]:
    """Why a flight's numbers need care: outside its model's validity domain, or cut
    off at ``t_max``."""
    from .status import Status

    warnings = []
    if not bool(flight.within_validity):
        warnings.append(
            f"the flight leaves the {options.model.name} model's validity domain "
            f"({options.model.validity_domain}) somewhere along it: fly it with a model that "
            "holds there (--model time-accurate)"
        )
    if int(flight.status) == Status.AIRBORNE:
        warnings.append(
            f"still airborne at t_max = {options.t_max:g} s: the outcomes cover only the "
            "flight so far (raise --t-max)"
        )
    return warnings


def _flight_record(design, throw, options, flight, warnings) -> dict:
    """``boomerang simulate --json``'s object (SI)."""
    import numpy as np

    from .objectives import circle_fit
    from .throw import tip_speed_ratio
    from .units import DEGREE

    spin = float(throw.spin)
    valid = np.asarray(flight.valid)
    track = np.where(valid[:, None], np.asarray(flight.position)[:, :2], 0.0)
    _, circle_radius = circle_fit(track, valid.astype(float))
    return {
        "design": design.name,
        "model": options.model.name,
        "inflow": str(options.model.inflow),
        "stall": bool(options.model.stall),
        "reversed_flow": getattr(options.model, "reversed_flow", None)
        if options.model.stall
        else None,
        "pitching_moment": bool(options.model.pitching_moment),
        "outcome": flight.status_name(),
        "succeeded": bool(flight.succeeded),
        "within_model_validity": bool(flight.within_validity),
        "warnings": warnings,
        "flight_time_s": flight.flight_time,
        "landing_point_m": flight.landing_point,
        "end_point_m": flight.end_position,
        "max_distance_m": flight.max_distance,
        "max_height_m": flight.max_height,
        "max_height_time_s": flight.max_height_time,
        "returned": bool(flight.returned),
        "final_inclination_deg": float(np.asarray(flight.euler)[valid][-1, 1]) / DEGREE,
        "circle_fit_radius_m": circle_radius,
        "closest_approach_m": flight.closest_approach,
        "closest_approach_time_s": flight.closest_approach_time,
        "catch_height_m": flight.catch_height,
        "catch_error_m": flight.catch_error,
        "launch_curvature_radius_m": flight.launch_curvature_radius,
        "steps": int(flight.steps),
        "spin_rad_s": spin,
        "chi_0": float(tip_speed_ratio(spin, design.reference_quantities().radius, throw.speed)),
    }


def _flight_rows(design, flight, result) -> list[tuple[str, str]]:
    """The human-readable table of `boomerang simulate`."""
    from .units import INCH

    far, top = float(flight.max_distance), float(flight.max_height)
    apex = float(flight.max_height_time)
    return [
        ("design, model", f"{design.name}, {result['model']}, inflow {result['inflow']}"),
        ("outcome", f"{result['outcome']} after {result['steps']} steps"),
        ("flight time", f"{float(flight.flight_time):.3f} s"),
        ("end point", "(" + ", ".join(f"{x:.2f}" for x in flight.end_position) + ") m"),
        ("max distance out", f"{far:.2f} m = {far / INCH:.0f} in"),
        ("max height", f"{top:.2f} m = {top / INCH:.0f} in at {apex:.2f} s"),
        (
            "closest approach on return",
            f"{float(flight.closest_approach):.2f} m at height {float(flight.catch_height):.2f} m"
            f" at {float(flight.closest_approach_time):.2f} s"
            if result["returned"]
            else "none (it did not come back)",
        ),
        ("launch path radius", f"{float(flight.launch_curvature_radius):.1f} m"),
        ("ground track circle", f"radius {float(result['circle_fit_radius_m']):.1f} m"),
        ("final inclination", f"{result['final_inclination_deg']:.1f} deg"),
    ]


def _check_track_arguments(args) -> None:
    """The synthetic-track options, and that its file can be written, before the flight."""
    from pathlib import Path

    from .validation import DesignError

    if not args.track_rate_hz > 0:
        raise DesignError(f"--track-rate-hz = {args.track_rate_hz:g}; must be > 0")
    if not args.track_noise_m >= 0:
        raise DesignError(f"--track-noise-m = {args.track_noise_m:g}; must be >= 0 (m)")
    path = Path(args.track_csv)
    if path.is_dir() or not path.parent.is_dir():
        where = "is a directory" if path.is_dir() else "is in a folder that does not exist"
        raise DesignError(f"--track-csv {args.track_csv}: {where}; give a file path")


def _simulate(args) -> int:
    from .design_io import load_design
    from .options import SimulationOptions
    from .trajectory import simulate

    if args.track_csv is not None:
        _check_track_arguments(args)
    design = load_design(args.design, args.coefficient_set)
    throw = _throw_from_args(args, design)
    options = SimulationOptions(
        model=_model_from_args(args), rtol=args.rtol, atol=args.rtol, t_max=args.t_max,
        **_air_and_gravity(args),
    )  # fmt: skip
    flight = simulate(design, throw, options)
    if args.track_csv is not None:
        from .track import synthetic_track, write_track_csv

        track = synthetic_track(flight, args.track_rate_hz, args.track_noise_m, args.seed)
        write_track_csv(track, args.track_csv)
    warnings = _flight_warnings(flight, options)
    result = {"throw": _throw_record(throw), **_flight_record(design, throw, options, flight,
                                                              warnings)}  # fmt: skip
    if args.plot:
        from .plotting import plot_flight

        plot_flight({args.model: flight}, args.plot, design=design, throw=throw)
        result["plot"] = str(args.plot)
    if args.track_csv is not None:
        result["track_csv"] = str(args.track_csv)
        result["track_points"] = track.n
    if args.json:
        print(jsonio.dumps(result, indent=2))
    else:
        rows = [("throw", _throw_line(result["throw"])), *_flight_rows(design, flight, result)]
        width = max(len(k) for k, _ in rows)
        for k, v in rows:
            print(f"{k:<{width}}  {v}")
        if args.plot:
            print(f"{'plot':<{width}}  {args.plot}")
        if args.track_csv is not None:
            print(f"{'track':<{width}}  {args.track_csv} ({track.n} points)")
        for warning in warnings:
            print(f"boomerang simulate: warning: {warning}", file=sys.stderr)
    # A flight that did not land or get caught (airborne at t_max, a failed solve, spin
    # lost) is not a result a script may take for one.
    return 0 if flight.succeeded else 1


def _optimize(args) -> int:
    from . import studies
    from .design_io import load_design
    from .validation import DesignError

    if args.study not in studies.STUDIES:
        raise DesignError(f"--study {args.study!r}; allowed: {', '.join(studies.STUDIES)}")
    # Every stage's count, checked before anything is loaded or traced (a study without
    # optimiser stages rejects both options).
    counts = studies.resolve_iterations(
        args.study, args.iterations, studies.parse_stage_iterations(args.stage_iterations)
    )
    design = load_design(args.design, args.coefficient_set)
    out = args.out or f"out/{args.study}"
    summary = studies.STUDIES[args.study](
        design=design, out=out, progress=not args.quiet, stage_iterations=counts
    )
    for line in studies.report(summary):
        print(line)
    return 0


def _free_space(args, design, throw):
    """The `DesignSpace` of ``--free`` (``name`` or ``name=LOW:HIGH`` in the variable's
    default unit: deg for angles, SI otherwise) about the design and the throw, and the
    alignment numbers among them (`boomerang_jax.fit.fit`'s ``alignment``)."""
    from .fit import default_variable
    from .parameters import ALIGNMENT_NUMBERS, VARIABLES, DesignSpace, Variable, _get
    from .validation import DesignError

    variables, alignment = [], []
    for item in filter(None, (part.strip() for part in args.free.split(","))):
        name, _, bounds = item.partition("=")
        if bounds:
            try:
                low, high = (float(x) for x in bounds.split(":"))
            except ValueError:
                raise DesignError(f"--free {item!r}: bounds are LOW:HIGH, two numbers") from None
            unit = "deg" if VARIABLES.get(name.split("[")[0]) == "angle" else None
            variable = Variable(name, low, high, unit)
        elif name in ALIGNMENT_NUMBERS:
            variable = default_variable(name, 0.0)
        else:
            probe = Variable(name, -1e300, 1e300)  # only to read the base value
            variable = default_variable(name, float(_get(design, throw, None, probe)))
        (alignment if name in ALIGNMENT_NUMBERS else variables).append(variable)
    if not variables:
        raise DesignError(
            "--free: name at least one design or release number, e.g. --free speed,inclination"
        )
    return DesignSpace(tuple(variables), design, throw), tuple(alignment)


def _track_starts(items, throw, n_tracks):
    """Each track's starting `Throw` from ``--track-start K:NAME=VALUE,...`` (release
    numbers only, in the variable's default unit), or None where none is given."""
    import equinox as eqx

    from .parameters import THROW_NUMBERS, VARIABLES, WIND_NUMBERS, _units, validated
    from .validation import DesignError

    if not items:
        return None
    throws = [throw] * n_tracks
    for item in items:
        index, colon, settings = item.partition(":")
        try:
            k = int(index)
        except ValueError:
            k = 0
        if not colon or not 1 <= k <= n_tracks:
            raise DesignError(
                f"--track-start {item!r}: give K:NAME=VALUE with K a track number, 1 to {n_tracks}"
            )
        for part in filter(None, (p.strip() for p in settings.split(","))):
            name, _, text = part.partition("=")
            if name not in THROW_NUMBERS + WIND_NUMBERS:
                raise DesignError(
                    f"--track-start {item!r}: {name!r} is not a release number; allowed: "
                    f"{', '.join(THROW_NUMBERS + WIND_NUMBERS)} (design numbers are shared "
                    "by every track: set them in the design file)"
                )
            try:
                value = float(text)
            except ValueError:
                raise DesignError(
                    f"--track-start {item!r}: {name} = {text!r} is not a number"
                ) from None
            units = _units(VARIABLES[name])
            value *= units[next(iter(units))]
            t = throws[k - 1]
            if name in WIND_NUMBERS:
                wind = t.wind.velocity.at[WIND_NUMBERS.index(name)].set(value)
                throws[k - 1] = eqx.tree_at(lambda w: w.wind.velocity, t, wind)
            else:
                throws[k - 1] = eqx.tree_at(lambda w, n=name: getattr(w, n), t, value)
    return [validated(t) for t in throws]


def _fit(args) -> int:
    from pathlib import Path

    from . import jsonio
    from .design_io import load_design, save_design
    from .fit import fit
    from .options import SimulationOptions
    from .track import load_track
    from .validation import DesignError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise DesignError(f"--out {args.out}: is a file; give a folder")
    tracks = [load_track(path) for path in args.tracks]
    design = load_design(args.design, args.coefficient_set)
    throw = _throw_from_args(args, design)
    space, alignment = _free_space(args, design, throw)
    throws = _track_starts(args.track_start, throw, len(tracks))
    options = SimulationOptions(model=_model_from_args(args), rtol=args.rtol, atol=args.rtol,
                                **_air_and_gravity(args))  # fmt: skip
    sources = ", ".join(t.source for t in tracks)
    if not args.quiet:
        free = ", ".join(space.names + tuple(v.name for v in alignment))
        points = sum(t.n for t in tracks)
        shared = " (design numbers shared, release numbers per track)" if len(tracks) > 1 else ""
        print(f"boomerang fit: {points} points of {sources}, free {free}{shared} ({args.model});"
              " compiling and fitting...", file=sys.stderr, flush=True)  # fmt: skip
    result = fit(space, tracks, options, alignment=alignment, loss=args.loss,
                 starts=args.starts, seed=args.seed, progress=not args.quiet,
                 throws=throws)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    record = {"tracks": [str(p) for p in args.tracks], "points": [t.n for t in tracks],
              "model": args.model, **result.as_dict()}  # fmt: skip
    (out / "fit.json").write_text(jsonio.dumps(record, indent=2))
    save_design(result.design, out / "fitted.toml",
                description=f"fitted to {sources} by boomerang fit",
                source=f"boomerang fit of {args.design}")  # fmt: skip
    from .plotting import plot_fit

    figures = []
    for k, track in enumerate(tracks):
        name = "fit.png" if len(tracks) == 1 else f"fit_{k + 1}.png"
        figures.append(out / name)
        free = ", ".join(result.names)
        plot_fit(track, result.track_residuals(k), figures[-1],
                 title=f"{design.name}: {args.model} model fitted to {track.source} "
                 f"(free {free}; rms {result.rms_residual_m:.3f} m)")  # fmt: skip
    if args.json:
        print(jsonio.dumps(record, indent=2))
    else:
        for name, value, error, unit, ok in zip(
            result.names,
            result.values,
            result.std_errors,
            result.units,
            result.identifiable,
            strict=True,
        ):
            flag = "" if ok else "  (not identifiable from this track)"
            print(f"{name:<18} {value:12.6g} +- {error:.3g} {unit}{flag}")
        print(f"rms residual {result.rms_residual_m:.4f} m; {result.iterations} iterations; "
              f"{'converged' if result.converged else 'NOT converged'}")  # fmt: skip
        for combination in result.unidentified:
            print(f"the track cannot determine: {combination}")
        for name in result.at_bounds:
            print(f"{name} ended at a bound of its range: widen it (--free {name}=LOW:HIGH)")
        written = [out / "fit.json", out / "fitted.toml", *figures]
        print(f"written: {', '.join(str(p) for p in written)}")
    return 0 if result.converged else 1


def build_parser() -> argparse.ArgumentParser:
    from .aero import REVERSED_FLOW
    from .fit import LOSSES, SCREEN_KEPT
    from .inflow import INFLOW_KINDS
    from .models import MODELS

    def add_model_arguments(command, default_model):
        command.add_argument("--model", choices=list(MODELS), default=default_model)
        command.add_argument(
            "--inflow", choices=INFLOW_KINDS, default="none",
            help="induced inflow through the disk (boomerang_jax.inflow; default none, the "
            "paper's BET: pair it with a 3D-fitted airfoil set, the others with a 2D one); "
            "vortex-wake: the blades' own prescribed vortex wake (boomerang_jax.vortex_wake; "
            "--model averaged only, about a minute a flight)",
        )  # fmt: skip
        command.add_argument(
            "--pitching-moment", action="store_true",
            help="add the section pitching moment about the mid-chord (C_m0 + C_ma alpha "
            "about the quarter chord, and the lift's quarter-chord arm)",
        )  # fmt: skip
        command.add_argument(
            "--stall", action="store_true",
            help="the section beyond linear: stall at airfoil.cl_max, drag to 90 deg, "
            "reversed flow (time-accurate model only)",
        )  # fmt: skip
        command.add_argument(
            "--reversed-flow", choices=REVERSED_FLOW, default=None,
            help="with --stall: a section in reversed flow is the same polar seen from its "
            "trailing edge (mirrored, the default) or the flat plate (separated)",
        )  # fmt: skip

    # allow_abbrev=False everywhere: no prefix matching of options, so that `--speed 25`
    # is an error rather than silently `--speed-mph 25`.
    parser = argparse.ArgumentParser(
        prog="boomerang", description="Boomerang flight dynamics (blade elements, in JAX).",
        allow_abbrev=False,
    )  # fmt: skip
    commands = parser.add_subparsers(dest="command", required=True)
    theory = commands.add_parser(
        "theory",
        allow_abbrev=False,
        help="mass properties and the paper's Sec. VII-VIII numbers for a design",
    )
    theory.add_argument("--design", default="vassberg_v", help="TOML file or built-in name")
    theory.add_argument("--coefficient-set", default=None, help="airfoil set, e.g. 2d or 3d")
    theory.add_argument("--theta-deg", type=float, default=75.0, help="inclination (deg)")
    theory.add_argument("--chi", type=float, default=1.0, help="tip-speed ratio omega R / V")
    theory.add_argument("--json", action="store_true", help="print one JSON object (SI)")
    theory.set_defaults(run=_theory)

    sim = commands.add_parser(
        "simulate",
        allow_abbrev=False,
        help="one BET-6DOF flight (defaults: the paper's Fig. 42 throw)",
    )
    _add_throw_arguments(sim)
    add_model_arguments(sim, "time-accurate")
    sim.add_argument("--rtol", type=float, default=1e-6, help="solver relative tolerance")
    sim.add_argument("--t-max", type=float, default=20.0, help="longest flight simulated (s)")
    sim.add_argument("--json", action="store_true", help="print one JSON object (SI)")
    sim.add_argument("--plot", default=None, help="write a PNG of the flight here")
    sim.add_argument(
        "--track-csv", default=None,
        help="write the flight as a synthetic track (CSV: t [s], x, y, z, sigma [m])",
    )  # fmt: skip
    sim.add_argument(
        "--track-rate-hz", type=float, default=60.0, help="synthetic track frame rate (Hz)"
    )
    sim.add_argument(
        "--track-noise-m", type=float, default=0.03,
        help="synthetic track noise, standard deviation per coordinate (m)",
    )  # fmt: skip
    sim.add_argument("--seed", type=int, default=0, help="synthetic track noise seed")
    sim.set_defaults(run=_simulate)

    fitting = commands.add_parser(
        "fit",
        allow_abbrev=False,
        help="fit design and release numbers to an observed track (least squares)",
    )
    fitting.add_argument(
        "tracks", nargs="+",
        help="track files (CSV or JSON: t, x, y, z, sigma); several: one boomerang's throws, "
        "the design numbers shared and the release numbers fitted per track",
    )  # fmt: skip
    _add_throw_arguments(fitting)
    add_model_arguments(fitting, "averaged")
    fitting.add_argument(
        "--free", required=True,
        help="numbers to fit, comma-separated: name or name=LOW:HIGH (deg for angles, SI "
        "otherwise), e.g. speed,inclination,cl0; wind_x, wind_y (m/s) for the wind; "
        "track_heading, track_x, track_y, track_z to place the track's frame (a camera's) "
        "in the thrower's",
    )  # fmt: skip
    fitting.add_argument(
        "--loss", choices=LOSSES, default="squared",
        help="squared (least squares, default), or huber or cauchy for tracks with outliers "
        "(the track must give sigma)",
    )  # fmt: skip
    fitting.add_argument(
        "--starts", type=int, default=0, metavar="N",
        help=f"multi-start: screen N random starts inside the bounds and fit the best "
        f"{SCREEN_KEPT} (default 0: one fit from the given throw)",
    )  # fmt: skip
    fitting.add_argument("--seed", type=int, default=0, help="multi-start screen seed")
    fitting.add_argument(
        "--track-start", action="append", default=[], metavar="K:NAME=VALUE[,NAME=VALUE]",
        help="the starting release numbers of track K (1-based, in the order given), in "
        "the variable's unit (deg for angles, SI otherwise), e.g. 2:speed=27,inclination=72; "
        "repeat for more tracks (default: every track starts from the throw options)",
    )  # fmt: skip
    fitting.add_argument("--rtol", type=float, default=1e-6, help="solver relative tolerance")
    fitting.add_argument("--out", default="out/fit", help="output folder")
    fitting.add_argument("--json", action="store_true", help="print fit.json to stdout")
    fitting.add_argument("--quiet", action="store_true", help="no progress line")
    fitting.set_defaults(run=_fit)

    optimize = commands.add_parser(
        "optimize",
        allow_abbrev=False,
        help="design optimisation studies (default: redesign the V-boomerang)",
    )
    optimize.add_argument("--design", default="vassberg_v", help="TOML file or built-in name")
    optimize.add_argument("--coefficient-set", default=None, help="airfoil set, e.g. 2d or 3d")
    optimize.add_argument(
        "--study", default="redesign", help="redesign (default), joint, sweep or robust"
    )
    optimize.add_argument(
        "--iterations", type=int, default=None, metavar="N",
        help="iterations of every optimiser stage of the study (>= 2; default: each "
        "stage's own, below); not for --study sweep, which runs no optimiser",
    )  # fmt: skip
    optimize.add_argument(
        "--stage-iterations", default=None, metavar="STAGE=N[,STAGE=N...]",
        help="iterations of the named stages, over --iterations. Stages and defaults: "
        "redesign: averaged=100 (BFGS, averaged model), refine=40 (Adam, time-accurate; "
        "0 skips it); joint: throw_only=100, design_and_throw=100 (BFGS); robust: "
        "nominal=40, robust=40 (BFGS); sweep: none",
    )  # fmt: skip
    optimize.add_argument("--out", default=None, help="output folder (default: out/<study>)")
    optimize.add_argument("--quiet", action="store_true", help="no progress bar")
    optimize.set_defaults(run=_optimize)

    carlo = commands.add_parser(
        "montecarlo",
        allow_abbrev=False,
        help="catch probability over scattered throws and winds (vmapped)",
    )
    _add_throw_arguments(carlo, release_height=1.3)
    carlo.add_argument(
        "--n", type=int, default=1000,
        help="number of sampled throws (invalid ones are not flown and count as misses)",
    )  # fmt: skip
    carlo.add_argument("--seed", type=int, default=0, help="jax.random seed")
    add_model_arguments(carlo, "averaged")
    carlo.add_argument("--catch-radius-m", type=float, default=1.0, help="a catch: error below")
    carlo.add_argument("--chunk", type=int, default=1024, help="throws per compiled batch")
    carlo.add_argument("--out", default="out/montecarlo", help="output folder")
    carlo.add_argument(
        "--sensitivity-samples", type=int, default=128,
        help="throws whose catch-error gradients are averaged (0: skip)",
    )  # fmt: skip
    carlo.add_argument("--json", action="store_true", help="print summary.json to stdout")
    carlo.add_argument("--quiet", action="store_true", help="no progress bar")
    carlo.set_defaults(run=_montecarlo)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from .cache import enable
    from .validation import DesignError

    enable()  # JAX's persistent compilation cache (boomerang_jax.cache)

    try:
        return args.run(args)
    except DesignError as error:
        print(f"boomerang {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
