"""The `hop` command-line tool.

Subcommands: `hop version`, `hop doctor`. Bad input exits with code 2 and one line on stderr.
"""

import argparse
import json
import platform
import sys

import hop_sim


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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="hop", description="Hopping-rover simulation stack.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("version", help="print versions")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_version)

    p = sub.add_parser("doctor", help="check rclpy, the rmw, the compiled interfaces and DDS settings")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.set_defaults(func=_cmd_doctor)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
