"""The `hop` command-line tool.

Subcommands: `hop version`, `hop doctor`, `hop takeoff`. Bad input exits with code 2 and one
line on stderr; a failed simulation exits with code 1.
"""

import argparse
import json
import math
import pathlib
import platform
import sys

import hop_sim

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / "config"
DEFAULT_TAKEOFF_CONFIG = CONFIG_DIR / "takeoff.yaml"


class UsageError(Exception):
    """Bad input from the command line: one line on stderr, exit code 2."""


def _cmd_version(args: argparse.Namespace) -> int:
    info = {"hop_sim": hop_sim.__version__, "python": platform.python_version()}
    try:
        from importlib.metadata import version

        info["rclpy"] = version("ros-kilted-rclpy")
    except Exception:
        info["rclpy"] = "not installed"
    if args.json:
        print(json.dumps(info))
    else:
        print(f"hop {info['hop_sim']} (python {info['python']}, rclpy {info['rclpy']}, ROS 2 Kilted)")
    return 0


def _cmd_doctor(args: argparse.Namespace) -> int:
    from hop_sim.doctor import run_checks

    checks = run_checks()
    if args.json:
        print(json.dumps([c.__dict__ for c in checks]))
    else:
        for c in checks:
            print(f"{'ok  ' if c.ok else 'FAIL'} {c.name}: {c.detail}")
    return 0 if all(c.ok for c in checks) else 1


def _result_summary(scenario, result, full: bool) -> dict:
    cfg = scenario.config
    summary: dict = {"ok": result.ok, "error": result.error, "terrain": cfg["terrain.preset"],
                     "mu": cfg["contact.friction_mu"], "rhs_evaluations": result.rhs_evaluations}
    takeoff = result.takeoff
    if takeoff is not None:
        summary["takeoff"] = {
            "v_h_m_s": takeoff.v_h_m_s, "theta_h_deg": math.degrees(takeoff.theta_h_rad),
            "time_s": takeoff.time_s, "micro_contacts": takeoff.micro_contacts,
            "position_m": list(takeoff.position_m), "velocity_m_s": list(takeoff.velocity_m_s),
            "arccot_mu_deg": math.degrees(math.atan2(1.0, cfg["contact.friction_mu"]))}
    if full:
        for name in ("touchdown", "settled"):
            event = getattr(result, name)
            summary[name] = None if event is None else {
                "time_s": event.time_s, "position_m": list(event.position_m),
                "distance_m": event.distance_m}
        summary["bounces"] = result.bounces
    return summary


def _print_summary(summary: dict) -> None:
    takeoff = summary.get("takeoff")
    if takeoff is not None:
        print(f"take-off on {summary['terrain']} (mu = {summary['mu']:g}): "
              f"v_h = {takeoff['v_h_m_s']:.5f} m/s, theta_h = {takeoff['theta_h_deg']:.2f} deg "
              f"(arccot mu = {takeoff['arccot_mu_deg']:.2f} deg), t = {takeoff['time_s']:.4f} s, "
              f"micro-contacts = {takeoff['micro_contacts']}")
    for name in ("touchdown", "settled"):
        event = summary.get(name)
        if event is not None:
            print(f"{name}: t = {event['time_s']:.2f} s, distance from take-off = "
                  f"{event['distance_m']:.4f} m")
    if "bounces" in summary:
        print(f"bounces: {summary['bounces']}")
    if not summary["ok"]:
        print(f"error: {summary['error']}", file=sys.stderr)


def _cmd_takeoff(args: argparse.Namespace) -> int:
    from hop_sim import config, scenario

    try:
        cfg = config.load(args.config, args.set)
        built = scenario.build(cfg)
    except config.ConfigError as exc:
        raise UsageError(str(exc)) from None
    result = built.run(follow="rest" if args.full else "takeoff")
    summary = _result_summary(built, result, args.full)
    if args.plot:
        from hop_sim.plots import plot_takeoff

        plot_takeoff(built, result, args.plot)
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
        if args.plot:
            print(f"plot: {args.plot}")
    return 0 if result.ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hop", description="Hopping-rover simulation stack.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("version", help="print versions")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_version)

    p = sub.add_parser("doctor", help="check rclpy, the rmw, the compiled interfaces and DDS settings")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.set_defaults(func=_cmd_doctor)

    p = sub.add_parser("takeoff", help="simulate the paper's take-off (and with --full, the landing)")
    p.add_argument("--config", type=pathlib.Path, default=DEFAULT_TAKEOFF_CONFIG,
                   help=f"ROS 2 parameter file (default: {DEFAULT_TAKEOFF_CONFIG.name})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set contact.friction_mu=0.75 (repeatable)")
    p.add_argument("--full", action="store_true", help="follow the hop to touchdown and rest")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=pathlib.Path, metavar="FILE.png", help="draw the take-off")
    p.set_defaults(func=_cmd_takeoff)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except UsageError as exc:
        print(f"hop: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
