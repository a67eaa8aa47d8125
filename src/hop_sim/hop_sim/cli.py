"""The `hop` command-line tool.

Subcommands: `hop version`, `hop doctor`, `hop takeoff`, `hop terrain`, `hop config`,
`hop record`, `hop replay`, `hop view`, `hop plot`, `hop demo`, `hop study`; each ``--help`` ends with examples. Bad input exits with code 2 and one line on stderr; a
failed simulation exits with code 1.
"""

import argparse
import json
from collections.abc import Callable
import math
import pathlib
import platform
import sys
import warnings

import hop_sim
from hop_sim import share
from hop_sim.errors import ConfigError

DEFAULT_TAKEOFF_CONFIG = share.config_file("takeoff.yaml")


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
    from hop_sim.ros.doctor import run_checks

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
    if result.takeoff is not None:
        summary["takeoff"] = _takeoff_summary(result.takeoff, cfg["contact.friction_mu"])
    if full:
        for name in ("touchdown", "settled"):
            event = getattr(result, name)
            summary[name] = None if event is None else {
                "time_s": event.time_s, "position_m": list(event.position_m),
                "distance_m": event.distance_m}
        summary["bounces"] = result.bounces
    return summary


def _takeoff_summary(takeoff, mu: float) -> dict:
    return {"v_h_m_s": takeoff.v_h_m_s, "theta_h_deg": math.degrees(takeoff.theta_h_rad),
            "time_s": takeoff.time_s, "micro_contacts": takeoff.micro_contacts,
            "position_m": list(takeoff.position_m), "velocity_m_s": list(takeoff.velocity_m_s),
            "arccot_mu_deg": math.degrees(math.atan2(1.0, mu))}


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

    if args.plot is not None and args.plot.name in ("", ".."):
        raise UsageError(f"--plot {str(args.plot)!r}: not a file name; give the figure's path, e.g. takeoff.png")
    _check_ensemble_arguments(args)
    own: dict = {}
    try:
        cfg = config.load(args.config, args.set, node_parameters=own)
        built = None if args.ensemble is not None else scenario.build(cfg)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    if own:
        # A node's parameter file (config/simulator.yaml, config/controller.yaml): its
        # configuration keys apply, the node's own parameters mean nothing to a take-off.
        print(f"hop: {args.config}: not used by a take-off (node parameters): {', '.join(own)}", file=sys.stderr)
    if built is None:
        return _takeoff_ensemble(args, cfg)
    from hop_sim.errors import SimulationError

    try:
        # The run itself (not only its result): the plot draws its closed-form flights.
        run = built.simulation.start(built.start_state(), built.brake, 0.0, "rest" if args.full else "takeoff")
        while not run.done:
            run.advance()
        result = run.result()
    except ConfigError as exc:  # a start position the terrain cannot take
        raise UsageError(str(exc)) from None
    except SimulationError as exc:  # the rover did not come to rest where it was placed
        print(f"error: {exc}", file=sys.stderr)
        return 1
    summary = _result_summary(built, result, args.full)
    if args.plot:
        from hop_sim.report.takeoff_plot import plot_takeoff

        try:
            plot_takeoff(built, result, args.plot, run.flights)
        except OSError as exc:
            raise UsageError(f"--plot {args.plot}: cannot write ({exc.strerror})") from None
        summary["plot"] = str(args.plot)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
        if args.plot:
            print(f"plot: {args.plot}")
    return 0 if result.ok else 1


#: The largest --ensemble: its members' overrides are drawn and held at once.
MAX_ENSEMBLE = 100000
#: The largest --seed of an ensemble: a study's largest seed (SQLite's INTEGER, study.checks.MAX_SEED).
MAX_ENSEMBLE_SEED = 2**63 - 1


def _check_ensemble_arguments(args: argparse.Namespace) -> None:
    if args.ensemble is None:
        if args.seed is not None:
            raise UsageError("--seed: seeds the draws of --ensemble N; give --ensemble too")
        return
    if not 2 <= args.ensemble <= MAX_ENSEMBLE:
        raise UsageError(f"--ensemble {args.ensemble}: must be 2 .. {MAX_ENSEMBLE} (perturbed take-offs)")
    if args.seed is not None and not 0 <= args.seed <= MAX_ENSEMBLE_SEED:
        raise UsageError(f"--seed {args.seed}: must be an integer in 0 .. {MAX_ENSEMBLE_SEED}")
    for given, flag in ((args.full, "--full"), (args.plot, "--plot")):
        if given:
            raise UsageError(f"--ensemble: reports take-offs only; leave out {flag}")


def _takeoff_ensemble(args: argparse.Namespace, cfg: dict) -> int:
    """``hop takeoff --ensemble N``: the take-off and N perturbed ones (``study.ensemble``)."""
    from hop_sim.errors import SimulationError
    from hop_sim.study.ensemble import EnsembleError, run_ensemble

    try:
        ensemble = run_ensemble(cfg, args.ensemble, args.seed or 0)
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    except (SimulationError, EnsembleError) as exc:  # no rest at the start; a worker died
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"hop: takeoff --ensemble {args.ensemble}: interrupted", file=sys.stderr)
        return 130
    central = ensemble.central
    summary: dict = {"ok": central.takeoff is not None, "error": central.error, "terrain": cfg["terrain.preset"],
                     "mu": cfg["contact.friction_mu"], "rhs_evaluations": central.rhs_evaluations}
    if central.takeoff is not None:
        summary["takeoff"] = _takeoff_summary(central.takeoff, cfg["contact.friction_mu"])
    summary["ensemble"] = ensemble.as_json()
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
        _print_band(summary)
    return 0 if summary["ok"] and ensemble.took_off else 1


def _print_band(summary: dict) -> None:
    e, central = summary["ensemble"], summary.get("takeoff") or {}
    print(f"ensemble of {e['size']} (seed {e['seed']}): {e['took_off']} took off; 5-95 % band "
          "(from the take-off above), min .. max:")
    for key, label, unit, digits in (("v_h_m_s", "v_h", "m/s", 5), ("theta_h_deg", "theta_h", "deg", 3),
                                     ("time_s", "t", "s", 4)):
        band = e["band"].get(key)
        if band is None:
            continue
        c = central.get(key)
        if c is None:
            offset = ""
        elif key == "theta_h_deg":
            offset = f" ({band['q05'] - c:+.3f} .. {band['q95'] - c:+.3f} deg)"
        else:
            offset = f" ({100 * (band['q05'] / c - 1):+.2f} % .. {100 * (band['q95'] / c - 1):+.2f} %)"
        print(f"  {label:<8}{band['q05']:.{digits}f} .. {band['q95']:.{digits}f} {unit}{offset}, "
              f"min .. max {band['min']:.{digits}f} .. {band['max']:.{digits}f}")
    failed = [m for m in e["members"] if m["error"]]
    if failed:
        print(f"  {len(failed)} of {e['size']} members gave no take-off; the first: {failed[0]['error']}")


def _cmd_record(args: argparse.Namespace) -> int:
    from hop_sim.bag.errors import RecordingError
    from hop_sim.ros.recorder import record

    try:
        return record(args.out, args.topics)
    except RecordingError as exc:
        raise UsageError(str(exc)) from None


def _cmd_replay(args: argparse.Namespace) -> int:
    from hop_sim.bag.errors import ReplayError
    from hop_sim.ros.replayer import run

    try:
        return run(args.file, rate=args.rate, loop=args.loop, topics=args.topics,
                   wait_s=args.wait, summary_only=args.summary, as_json=args.json,
                   skip_damaged=args.skip_damaged)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None


def _cmd_view(args: argparse.Namespace) -> int:
    from hop_sim.ros.live_view import view

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port {args.port}: must be 0 .. 65535")
    try:
        return view(args.port)
    except OSError as exc:
        raise UsageError(str(exc)) from None


def _cmd_terrain(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from hop_sim import config, scenario
    from hop_sim.model.mesh import MESH_FORMATS, export_terrain_mesh
    from hop_sim.model.rockfield import SHAPES

    if args.list:
        return _list_presets(args.json)
    if args.preset is None:
        raise UsageError("terrain: give --preset NAME (hop terrain --list shows them)")
    if args.export is not None and args.export.suffix.lower().lstrip(".") not in MESH_FORMATS:
        raise UsageError(f"--export {args.export}: unsupported mesh format (use .stl, .obj or .glb)")
    overrides = [f"terrain.preset={args.preset}", *args.set]
    if args.seed is not None:
        overrides.append(f"terrain.seed={args.seed}")
    try:
        cfg = config.load(None, overrides)
        start = time.perf_counter()
        built = scenario.terrain_from_config(cfg)
        build_s = time.perf_counter() - start
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    summary: dict = {"preset": cfg["terrain.preset"], "seed": cfg["terrain.seed"],
                     "rock_count": built.rock_count, "build_time_s": build_s}
    if built.rock_count:
        d = built.diameters_m
        summary.update(size_m=built.spec.size_m, d_min_m=float(d.min()), d_median_m=float(np.median(d)),
                       d_max_m=float(d.max()), max_top_m=float(built.tops_m.max()),
                       shapes={name: int(np.count_nonzero(built.kinds == i)) for i, name in enumerate(SHAPES)})
    if args.export is not None:
        try:
            mesh = export_terrain_mesh(built, args.export)
        except OSError as exc:
            raise UsageError(f"--export {args.export}: cannot write ({exc.strerror})") from None
        summary["export"] = {"path": str(args.export), "triangles": len(mesh.faces)}
    if args.json:
        print(json.dumps(summary))
        return 0
    if built.rock_count:
        print(f"{summary['preset']} (seed {summary['seed']}): {built.rock_count} rocks on "
              f"{summary['size_m']:g} m x {summary['size_m']:g} m, built in {build_s:.2f} s")
        print(f"  d (circumscribed diameter): min {100 * summary['d_min_m']:.3f} cm, median "
              f"{100 * summary['d_median_m']:.3f} cm, max {100 * summary['d_max_m']:.3f} cm; "
              f"highest top {100 * summary['max_top_m']:.2f} cm")
        print("  shapes: " + ", ".join(f"{name} {count}" for name, count in summary["shapes"].items()))
    else:
        print(f"{summary['preset']}: the ground plane alone, no rocks")
    if args.export is not None:
        print(f"  mesh: {args.export} ({summary['export']['triangles']} triangles)")
    return 0


def _list_presets(as_json: bool) -> int:
    from hop_sim.model.rockfield import PRESETS, RockFieldSpec

    rows = []
    for name, bin_m in PRESETS.items():
        row = {"preset": name, "d_min_m": None, "d_max_m": None, "rock_count": 0}
        if bin_m is not None:
            row.update(d_min_m=bin_m[0], d_max_m=bin_m[1], rock_count=RockFieldSpec(*bin_m, name=name).count)
        rows.append(row)
    if as_json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        if row["d_min_m"] is None:
            print(f"{row['preset']:<14} the ground plane alone, no rocks")
        else:
            print(f"{row['preset']:<14} rocks of {100 * row['d_min_m']:g}-{100 * row['d_max_m']:g} cm "
                  f"(circumscribed diameter), {row['rock_count']} on the default 2 m x 2 m field (eq. 19)")
    return 0


def _cmd_config(args: argparse.Namespace) -> int:
    from hop_sim import config

    keys = [k for k in config.DEFAULTS if k == args.key or k.startswith(args.key.rstrip(".") + ".")] \
        if args.key else list(config.DEFAULTS)
    if not keys:
        raise UsageError(f"config: {args.key}: no such key or section{config.did_you_mean(args.key)}; "
                         f"sections: {', '.join(config.SECTIONS)}")
    rows = []
    for key in keys:
        text, bounds = config.KEYS[key]
        rows.append({"key": key, "default": config.DEFAULTS[key], "unit": config.unit_of(key),
                     "range": None if bounds is None else list(bounds), "meaning": text})
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        bounds = "" if row["range"] is None else f"  range {row['range'][0]:g} .. {row['range'][1]:g}"
        unit = f" {row['unit']}" if row["unit"] else ""
        print(f"{row['key']} = {json.dumps(row['default'])}{unit}{bounds}\n    {row['meaning']}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from hop_sim.bag.errors import ReplayError
    from hop_sim.bag.plot import plot_recording

    out = args.out if args.out is not None else args.file.with_suffix(".png")
    if out.suffix.lower() != ".png":
        raise UsageError(f"--out {out}: the figure is written as PNG; give a .png name")
    try:
        plot_recording(args.file, out)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write ({exc.strerror})") from None
    print(f"plot: {out}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from hop_sim.study import forkserver

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.workers is not None and args.scheduler is not None:
        raise UsageError("--workers: the scheduler's cluster has its own workers; give --workers or --scheduler")
    if args.scheduler is None:
        forkserver.start()
    from hop_sim.report.analyze import json_default
    from hop_sim.study import pipeline
    from hop_sim.study.spec import StudyError

    try:
        report = pipeline.run_and_report(args.file, args.out, workers=args.workers, scheduler=args.scheduler,
                                         progress=not args.json)
    except StudyError as exc:
        raise UsageError(str(exc)) from None
    except pipeline.Interrupted as exc:
        print(f"hop: {exc}", file=sys.stderr)
        return 130
    outcome, out = report.outcome, report.out
    if args.json:
        print(json.dumps(report.as_json(), default=json_default))
    else:
        print(f"study {report.study.name}: {outcome.total} runs, {outcome.skipped} already finished, "
              f"{outcome.finished} run now ({outcome.failed} failed, {outcome.lost} lost) in "
              f"{outcome.wall_time_s:.1f} s ({outcome.takeoffs_per_s:.2f} take-offs/s)")
        print(f"results: {report.results}, {report.csv}")
        print(f"report: {report.summary['report']} ({len(report.summary['figures'])} figures in {out / 'figures'})")
    if outcome.lost:
        print(f"hop: study {report.study.name}: {outcome.lost_summary()}", file=sys.stderr)
    return 1 if outcome.lost else 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from hop_sim import config
    from hop_sim.ros import demo

    if not (math.isfinite(args.target) and args.target > 0):
        raise UsageError(f"--target {args.target!r}: must be a finite distance > 0 (m)")
    if str(args.out) == ".":
        raise UsageError(f"--out {str(args.out)!r}: give the demo its own folder (default out/demo)")
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out}: exists and is not a folder")
    # The configuration keys among --set are checked here, at once; the simulator checks the
    # rest (its own parameters) as it starts.
    settings = [kv for kv in args.set if kv.partition("=")[0].strip() in config.DEFAULTS]
    try:
        config.load(share.config_file("simulator.yaml"), settings, node_parameters={})
    except ConfigError as exc:
        raise UsageError(str(exc)) from None
    sim_args = ["--ros-args", "--params-file", str(share.config_file("simulator.yaml"))]
    sim_args += [a for kv in args.set for a in ("-p", kv.replace("=", ":=", 1))]
    ctl_args = ["--ros-args", "--params-file", str(share.config_file("controller.yaml"))]
    try:
        return demo.run(args.out, args.target, args.heading, args.json, sim_args, ctl_args, replay_s=3.0)
    except demo.DemoError as exc:
        print(f"hop: demo: {exc}", file=sys.stderr)
        return exc.exit_code


# Two or three examples for each command's --help.
EXAMPLES = {
    "hop": ["hop takeoff                                  # the paper's take-off on flat ground",
            "hop takeoff --set terrain.preset=rocks_5_6cm --plot takeoff.png",
            "hop config contact                           # the contact keys, defaults, units, ranges"],
    "version": ["hop version", "hop version --json"],
    "doctor": ["hop doctor", "hop doctor --json"],
    "takeoff": ["hop takeoff --set contact.friction_mu=0.75 --set terrain.preset=rocks_11_12cm --json",
                "hop takeoff --ensemble 16 --seed 1           # and 16 perturbed take-offs: their band",
                "hop takeoff --config config/simulator.yaml --full --plot hop.png"],
    "terrain": ["hop terrain --list", "hop terrain --preset rocks_1_2cm --seed 3",
                "hop terrain --preset rocks_11_12cm --export rocks.glb"],
    "config": ["hop config                  # every key", "hop config terrain          # one section",
               "hop config contact.friction_mu --json"],
    "record": ["hop record --out run.mcap", "hop record --out run.mcap --topics /rover/state /hop/takeoff"],
    "replay": ["hop replay run.mcap --summary", "hop replay run.mcap --rate 100",
               "hop replay run.mcap --topics /tf /rover/state --loop"],
    "view": ["hop view                   # ws://127.0.0.1:8765: open it in Foxglove with config/foxglove_layout.json",
             "hop view --port 0          # any free port; the URL is printed on stderr"],
    "plot": ["hop plot out/demo/demo.mcap", "hop plot run.mcap --out run.png"],
    "study": ["hop study config/studies/paper.yaml --out out/paper",
              "hop study config/studies/paper.yaml --workers 2 --json",
              "hop study config/studies/paper.yaml --scheduler tcp://127.0.0.1:8786"],
    "demo": ["hop demo", "hop demo --target 3 --set terrain.preset=rocks_5_6cm",
             "hop demo --out out/demo2 --json"],
}


def _examples(command: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in EXAMPLES[command])


class _Parser(argparse.ArgumentParser):
    """argparse's parser, its errors one line (``hop: takeoff: unrecognized arguments: -x``,
    exit 2) instead of the usage and the error; ``--help`` shows the usage."""

    def error(self, message: str):
        name = self.prog.removeprefix("hop").strip()
        raise UsageError(f"{name}: {message}" if name else message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hop", description="Hopping-rover simulation stack.",
                                     epilog=_examples("hop"), formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, epilog=_examples(name),
                              formatter_class=argparse.RawDescriptionHelpFormatter)

    p = command("version", help="print versions")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_version)

    p = command("doctor", help="check rclpy, the rmw, the compiled interfaces and DDS settings")
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.set_defaults(func=_cmd_doctor)

    p = command("takeoff", help="simulate the paper's take-off (and with --full, the landing)")
    p.add_argument("--config", type=pathlib.Path, default=DEFAULT_TAKEOFF_CONFIG,
                   help=f"ROS 2 parameter file (default: {DEFAULT_TAKEOFF_CONFIG.name})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key, e.g. --set contact.friction_mu=0.75 (repeatable)")
    p.add_argument("--full", action="store_true", help="follow the hop to touchdown and rest")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=pathlib.Path, metavar="FILE.png", help="draw the take-off")
    p.add_argument("--ensemble", type=int, metavar="N",
                   help="also N >= 2 take-offs under perturbed start pose, tilt, contact and tolerance "
                        "(hop_sim.study.ensemble), in parallel: the band of v_h, theta_h and t")
    p.add_argument("--seed", type=int, metavar="S", help="seed of the --ensemble draws (default 0)")
    p.set_defaults(func=_cmd_takeoff)

    p = command("terrain", help="build a terrain preset, print its rocks, optionally export a mesh")
    p.add_argument("--list", action="store_true", help="list the presets and their rock sizes")
    p.add_argument("--preset", metavar="NAME",
                   help="flat, rocks_1_2cm, rocks_3_4cm, rocks_5_6cm, rocks_7_8cm, rocks_9_10cm or rocks_11_12cm")
    p.add_argument("--seed", type=int, help="rock field seed (default: terrain.seed, 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a terrain key, e.g. --set terrain.alpha=2 (repeatable)")
    p.add_argument("--export", type=pathlib.Path, metavar="FILE.{stl,obj,glb}", help="write the terrain mesh")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_terrain)

    p = command("config", help="list the configuration keys: default, unit, range, meaning")
    p.add_argument("key", nargs="?", default="", metavar="KEY|SECTION",
                   help="one key (contact.friction_mu) or section (contact); default: all")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=_cmd_config)

    _add_run_commands(command)
    return parser


def _add_run_commands(command: Callable[[str, str], argparse.ArgumentParser]) -> None:
    """The commands that run the ROS 2 stack or many take-offs: record, replay, view, plot, study, demo."""
    from hop_sim.ros.recorder import add_arguments as add_record_arguments
    from hop_sim.ros.live_view import add_arguments as add_view_arguments
    from hop_sim.ros.replayer import DEFAULT_WAIT_S

    p = command("record", help="record the stack's topics to MCAP until Ctrl-C")
    add_record_arguments(p)
    p.set_defaults(func=_cmd_record)

    p = command("replay", help="publish a recording's messages again, or summarise it")
    p.add_argument("file", metavar="FILE.mcap", help="a recording made by hop record")
    p.add_argument("--rate", type=float, default=1.0,
                   help="speed factor: 2 plays twice as fast (default 1)")
    p.add_argument("--loop", action="store_true", help="start over at the end until Ctrl-C")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    p.add_argument("--wait", type=float, default=DEFAULT_WAIT_S, metavar="SECONDS",
                   help="before the first message, wait up to this long until every topic "
                        f"has a subscriber (default {DEFAULT_WAIT_S:g})")
    p.add_argument("--summary", action="store_true",
                   help="print topics, counts, duration, take-offs and landings; no ROS")
    p.add_argument("--skip-damaged", action="store_true",
                   help="leave out damaged chunks and messages that do not decode, and say how "
                        "many (default: a damaged file is an error naming the first)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_replay)

    p = command("view", help="serve the running stack to Foxglove over a WebSocket until Ctrl-C")
    add_view_arguments(p)
    p.set_defaults(func=_cmd_view)

    p = command("plot", help="draw a recording: the hops over the terrain, from above and the side, and time histories")
    p.add_argument("file", type=pathlib.Path, metavar="FILE.mcap", help="a recording made by hop record or hop demo")
    p.add_argument("--out", type=pathlib.Path, metavar="FILE.png", help="the figure (default: FILE.png beside the recording)")
    p.set_defaults(func=_cmd_plot)

    p = command("study", help="run a study file (many take-offs, in parallel), then its figures and report")
    p.add_argument("file", type=pathlib.Path, metavar="FILE.yaml", help="a study definition, e.g. config/studies/paper.yaml")
    p.add_argument("--out", metavar="DIR",
                   help="folder for results.sqlite, results.csv, figures/ and report.md (default: the file's output)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="use this Dask scheduler (e.g. tcp://127.0.0.1:8786) "
                                                          "instead of a local cluster")
    p.add_argument("--json", action="store_true", help="no progress bar; print one JSON summary")
    p.set_defaults(func=_cmd_study)

    p = command("demo", help="simulator + controller + recorder: plan and execute a hop, replay it")
    p.add_argument("--target", type=float, default=2.0, help="hop distance to plan for (m, default 2)")
    p.add_argument("--heading", type=float, default=0.0, help="hop direction about +z from +x (rad)")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out") / "demo",
                   help="folder for the recording and the node logs (default out/demo)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="simulator parameter, e.g. --set terrain.preset=rocks_5_6cm (repeatable)")
    p.add_argument("--json", action="store_true", help="print one JSON summary")
    p.set_defaults(func=_cmd_demo)


def main(argv: list[str] | None = None) -> int:
    # A solver's own warnings (LSODA's "repeated convergence failures") are not for the user:
    # the run's result says what failed, in one line.
    warnings.filterwarnings("ignore", category=UserWarning, module=r"scipy\.integrate")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        return args.func(args)
    except UsageError as exc:
        # A line break or another control character in what was typed is shown escaped, so the
        # message stays one line.
        message = "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(exc))
        print(f"hop: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
