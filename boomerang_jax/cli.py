"""The ``boomerang`` command line.

``boomerang theory``: a design's mass properties and the paper's Sec. VII-VIII numbers.
Bad input prints one line naming the field and the allowed range, and exits with 2.
"""

import argparse
import json
import sys


def _theory(args) -> int:
    from .design_io import load_design
    from .summary import theory_summary
    from .units import DEGREE, INCH

    design = load_design(args.design, args.coefficient_set)
    result = theory_summary(design, args.theta_deg * DEGREE, args.chi)
    if args.json:
        print(json.dumps(result, indent=2))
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="boomerang", description="Boomerang flight dynamics (blade elements, in JAX)."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    theory = commands.add_parser(
        "theory", help="mass properties and the paper's Sec. VII-VIII numbers for a design"
    )
    theory.add_argument("--design", default="vassberg_v", help="TOML file or built-in name")
    theory.add_argument("--coefficient-set", default=None, help="airfoil set, e.g. 2d or 3d")
    theory.add_argument("--theta-deg", type=float, default=75.0, help="inclination (deg)")
    theory.add_argument("--chi", type=float, default=1.0, help="tip-speed ratio omega R / V")
    theory.add_argument("--json", action="store_true", help="print one JSON object (SI)")
    theory.set_defaults(run=_theory)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from .validation import DesignError

    try:
        return args.run(args)
    except DesignError as error:
        print(f"boomerang {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
