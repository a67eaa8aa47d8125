"""Damaged or planted output folders and study files: a bad ``results.sqlite``, a symbolic link
where an output file goes, an empty or unwritable ``--out``, bad values in a study file. Each is a
one-line error with exit code 2 before any run, or (for links) is replaced, never written through."""

import contextlib
import copy
import io
import json
import os
import pathlib
import shutil
import sqlite3

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hop_sim import cli, files
from hop_sim.study import pipeline, store
from hop_sim.study.spec import MAX_RUNS, StudyError, load_study

# Two take-offs on flat ground (about 10 ms each) and their figures.
TINY = ("name: tiny\nparts:\n  - name: mu\n    analysis: sweep\n    terrains: [flat]\n"
        "    grid: {contact.friction_mu: [0.45, 0.75]}\n")
OUTPUT_NAMES = ("results.csv", "report.md", "summary.json", "figures/mu_sweep.png", "figures/mu_sweep.svg")


@pytest.fixture
def tiny(tmp_path) -> pathlib.Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture
def no_runs(monkeypatch):
    """The pipeline's run phase fails the test if it is reached."""
    def run_study(*args, **kwargs):
        raise AssertionError("the study ran")
    monkeypatch.setattr(pipeline, "run_study", run_study)


def _one_line_error(capsys, argv: list[str]) -> str:
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert err.count("\n") == 1 and err.startswith("hop: ") and "Traceback" not in err, err
    return err.strip()


def _results_db(path: pathlib.Path, rows: int = 50) -> None:
    """A results database as a study leaves it, with ``rows`` rows of realistic size."""
    with store.ResultStore(path) as db:
        db._db.executemany(
            "INSERT INTO runs (id, study, part, idx, terrain, terrain_seed, overrides, config, ok) "
            "VALUES (?, 's', 'p', ?, 'flat', 0, '{}', ?, 1)",
            [(f"{i:016x}", i, json.dumps({f"key.{k}": k * 0.5 for k in range(60)})) for i in range(rows)])
        db._db.commit()


# --- results.sqlite ----------------------------------------------------------------------------

def _corrupt(db: pathlib.Path) -> None:
    _results_db(db, 400)
    data = bytearray(db.read_bytes())
    data[8192:8192 + 4096] = b"\xa5" * 4096
    db.write_bytes(bytes(data))


def _truncated(db: pathlib.Path) -> None:
    _results_db(db, 400)
    os.truncate(db, db.stat().st_size // 2 // 4096 * 4096)


def _other_program(db: pathlib.Path) -> None:
    with sqlite3.connect(db) as con:
        con.execute("CREATE TABLE invoices (number INTEGER PRIMARY KEY, total REAL)")
        con.execute("INSERT INTO invoices VALUES (1, 9.5)")


def _other_columns(db: pathlib.Path) -> None:
    with sqlite3.connect(db) as con:
        con.execute("CREATE TABLE runs (id TEXT PRIMARY KEY, speed REAL)")


def _link(db: pathlib.Path) -> None:
    target = db.parent.parent / "elsewhere.sqlite"
    _results_db(target, 1)
    db.symlink_to(target)


def _wal_link(db: pathlib.Path) -> None:
    (db.parent.parent / "elsewhere").write_text("keep")
    pathlib.Path(f"{db}-wal").symlink_to(db.parent.parent / "elsewhere")


def _figures_link(db: pathlib.Path) -> None:
    (db.parent.parent / "elsewhere").mkdir()
    (db.parent / "figures").symlink_to(db.parent.parent / "elsewhere")


def _csv_folder(db: pathlib.Path) -> None:
    (db.parent / "results.csv").mkdir()


def _fifo(db: pathlib.Path) -> None:
    os.mkfifo(db)


DAMAGED = {
    "corrupt": (_corrupt, "results.sqlite: not a readable SQLite database (damaged: Page 3: btreeInitPage() "
                          "returns error code 11)"),
    "truncated": (_truncated, "results.sqlite: not a readable SQLite database ("),
    "not_a_database": (lambda db: db.write_text("name,value\n1,2\n" * 100),
                       "results.sqlite: not a readable SQLite database (file is not a database)"),
    "folder": (lambda db: db.mkdir(), "results.sqlite: is a folder, not a results database"),
    "fifo": (_fifo, "results.sqlite: not a regular file"),
    "other_program": (_other_program, "results.sqlite: holds tables of another program (invoices), not a study's results"),
    "other_columns": (_other_columns, "results.sqlite: table runs has other columns than a study's "
                                      "(missing: study, part, idx"),
    "symlink": (_link, "results.sqlite: is a symbolic link; the results database must be a regular file"),
    "wal_symlink": (_wal_link, "results.sqlite-wal: is a symbolic link"),
    "figures_symlink": (_figures_link, "figures: is a symbolic link; the study writes its figures into a real folder there"),
    "csv_folder": (_csv_folder, "results.csv: is a folder; the study writes a file there"),
}


@pytest.mark.parametrize("damage", DAMAGED, ids=str)
def test_damaged_output_folder_is_a_one_line_error_before_any_run(tmp_path, tiny, capsys, no_runs, damage):
    make, words = DAMAGED[damage]
    out = tmp_path / "out"
    out.mkdir()
    make(out / "results.sqlite")
    before = {p: (p.is_symlink(), p.is_file() and p.read_bytes()) for p in out.rglob("*")}
    err = _one_line_error(capsys, ["study", str(tiny), "--out", str(out)])
    assert f"{out}/{words}" in err
    assert {p: (p.is_symlink(), p.is_file() and p.read_bytes()) for p in out.rglob("*")} == before
    assert not (out / "report.md").exists()


def test_a_foreign_database_is_left_without_the_study_tables(tmp_path, tiny, capsys, no_runs):
    out = tmp_path / "out"
    out.mkdir()
    _other_program(out / "results.sqlite")
    _one_line_error(capsys, ["study", str(tiny), "--out", str(out)])
    with sqlite3.connect(out / "results.sqlite") as con:
        assert [r[0] for r in con.execute("SELECT name FROM sqlite_master")] == ["invoices"]


def test_an_empty_file_and_a_database_without_the_newer_table_are_accepted(tmp_path):
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    store.check_results(empty)
    older = tmp_path / "older.sqlite"
    _results_db(older, 3)
    with sqlite3.connect(older) as con:
        con.execute("DROP TABLE control_runs")
    store.check_results(older)
    with store.ResultStore(older) as db:
        assert len(db.finished_ids()) == 3


def test_replacing_a_link_leaves_its_target_untouched(tmp_path):
    target = tmp_path / "target.txt"
    target.write_text("precious")
    link = tmp_path / "out.txt"
    link.symlink_to(target)
    files.write(link, "new")
    assert not link.is_symlink() and link.read_text() == "new"
    assert target.read_text() == "precious"


def test_a_failed_write_leaves_the_old_file_and_no_temporary_file(tmp_path):
    path = tmp_path / "report.md"
    path.write_text("old")
    with pytest.raises(RuntimeError), files.replacing(path) as handle:
        handle.write("half of the new")
        raise RuntimeError("interrupted")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]


def test_a_folder_or_an_empty_name_is_an_os_error(tmp_path):
    (tmp_path / "dir").mkdir()
    for path in (tmp_path / "dir", pathlib.Path(""), pathlib.Path(".")):
        with pytest.raises(IsADirectoryError):
            files.write(path, "x")
    assert [p.name for p in tmp_path.iterdir()] == ["dir"]


def test_a_file_that_cannot_be_made_is_an_os_error_naming_it(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(NotADirectoryError) as error:
        files.write(blocker / "x.csv", "x")
    assert error.value.filename == str(blocker / "x.csv")


def test_a_new_file_has_the_permissions_of_a_plain_open(tmp_path):
    files.write(tmp_path / "a", "x")
    (tmp_path / "b").write_text("x")
    assert (tmp_path / "a").stat().st_mode == (tmp_path / "b").stat().st_mode


def _plant_links(out: pathlib.Path, names) -> dict[pathlib.Path, pathlib.Path]:
    """A link at each name in ``out``, each to its own file outside; link -> target."""
    targets = out.parent / "targets"
    targets.mkdir()
    links = {}
    for i, name in enumerate(names):
        link = out / name
        link.parent.mkdir(parents=True, exist_ok=True)
        target = targets / f"{i}.txt"
        target.write_text(f"target {i}")
        link.symlink_to(target)
        links[link] = target
    return links


@pytest.fixture(scope="module")
def linked_run(tmp_path_factory):
    """The tiny study run once by ``hop study`` into a folder with a link at each output name:
    (study file, output folder, {link: its target}, exit code, the JSON summary)."""
    root = tmp_path_factory.mktemp("linked")
    tiny = root / "tiny.yaml"
    tiny.write_text(TINY)
    out = root / "out"
    links = _plant_links(out, OUTPUT_NAMES)
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main(["study", str(tiny), "--out", str(out), "--workers", "1", "--json"])
    return tiny, out, links, code, json.loads(stdout.getvalue())


def _copy(out: pathlib.Path, tmp_path: pathlib.Path) -> pathlib.Path:
    copy = tmp_path / "out"
    shutil.copytree(out, copy, symlinks=True)
    return copy


def test_study_outputs_replace_planted_links_and_leave_their_targets(linked_run):
    _tiny, out, links, code, summary = linked_run
    assert code == 0 and (summary["finished"], summary["skipped"]) == (2, 0)
    for i, (link, target) in enumerate(links.items()):
        assert not link.is_symlink() and link.stat().st_size > 0, link
        assert target.read_text() == f"target {i}"
    assert (out / "results.csv").read_text().count("\n") == 3
    assert not list(out.rglob(".*.tmp"))


def test_a_study_resumes_from_its_own_database_and_rewrites_its_outputs(linked_run, tmp_path, capsys):
    tiny, done, *_ = linked_run
    out = _copy(done, tmp_path)
    assert cli.main(["study", str(tiny), "--out", str(out), "--workers", "1", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["finished"], again["skipped"]) == (0, 2)
    assert (out / "results.csv").read_text() == (done / "results.csv").read_text()
    assert sorted(p.name for p in out.iterdir()) == ["figures", "report.md", "results.csv", "results.sqlite",
                                                     "summary.json"]


def test_an_output_that_cannot_be_written_after_the_runs_is_a_one_line_error_and_keeps_them(linked_run, tmp_path,
                                                                                              capsys):
    tiny, done, *_ = linked_run
    out = _copy(done, tmp_path)
    figure = out / "figures" / "mu_sweep.png"
    figure.unlink()
    figure.mkdir()
    err = _one_line_error(capsys, ["study", str(tiny), "--out", str(out), "--json"])
    assert err == (f"hop: {figure}: cannot write (Is a directory); the 2 finished runs are kept in "
                   f"{out / 'results.sqlite'}")
    with store.ResultStore(out / "results.sqlite") as db:
        assert len(db.finished_ids()) == 2
    assert not list(out.rglob(".*.tmp"))


def test_hop_takeoff_plot_and_terrain_export_replace_planted_links(tmp_path, capsys):
    links = _plant_links(tmp_path / "out", ("takeoff.png", "flat.stl"))
    assert cli.main(["takeoff", "--plot", str(tmp_path / "out" / "takeoff.png")]) == 0
    assert cli.main(["terrain", "--preset", "flat", "--export", str(tmp_path / "out" / "flat.stl")]) == 0
    capsys.readouterr()
    for i, (link, target) in enumerate(links.items()):
        assert not link.is_symlink() and link.stat().st_size > 0
        assert target.read_text() == f"target {i}"
    assert (tmp_path / "out" / "takeoff.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_hop_plot_replaces_a_planted_link(tmp_path, capsys):
    from hop_msgs.msg import RoverState
    from rclpy.qos import QoSProfile
    from rclpy.serialization import serialize_message

    from hop_sim.bag import plot as recording_plot
    from hop_sim.bag.definitions import message_definition
    from hop_sim.bag.qos import offered_qos
    from hop_sim.bag.writer import McapRecording
    from hop_sim.ros import convert

    recording = tmp_path / "hop.mcap"
    kind = "hop_msgs/msg/RoverState"
    with McapRecording(recording) as rec:
        rec.add_topic(recording_plot.STATE_TOPIC, kind, message_definition(kind), [offered_qos(QoSProfile(depth=10))])
        for i in range(3):
            state = RoverState()
            state.header.stamp = convert.stamp(float(i))
            state.pose.position.z = 0.1 + 0.01 * i
            rec.write(recording_plot.STATE_TOPIC, serialize_message(state), i, i)
    [(link, target)] = _plant_links(tmp_path / "out", ["hop.png"]).items()
    assert cli.main(["plot", str(recording), "--out", str(link)]) == 0
    assert not link.is_symlink() and link.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert target.read_text() == "target 0"


# --- the output folder ----------------------------------------------------------------------------

def test_an_empty_out_is_a_one_line_error_and_writes_nothing(tmp_path, tiny, capsys, monkeypatch, no_runs):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    err = _one_line_error(capsys, ["study", str(tiny), "--out", ""])
    assert err == "hop: --out '': an empty path; give the output folder"
    assert list(work.iterdir()) == []


def test_an_out_that_cannot_be_a_folder_is_a_one_line_error(tmp_path, tiny, capsys, no_runs):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for out, words in ((blocker, "exists and is not a folder"), (blocker / "out", "output folder not writable (Not a directory)")):
        assert _one_line_error(capsys, ["study", str(tiny), "--out", str(out)]) == f"hop: --out {out}: {words}"
    assert blocker.read_text() == ""


# --- values in the study file ---------------------------------------------------------------------

def _study(tmp_path: pathlib.Path, part: str, top: str = "") -> pathlib.Path:
    path = tmp_path / "s.yaml"
    path.write_text(f"name: s\n{top}parts:\n  - name: p\n    terrains: [flat]\n{part}")
    return path


BIG = "9" * 400   # an integer beyond any float
GRID = "    grid: {contact.friction_mu: [0.5]}\n"
POSITIONS = "    analysis: positions\n"
CONTROL = "    analysis: control\n"


BAD_VALUES = [
    ("    analysis: [sweep]\n" + GRID, "", "parts[0] (p).analysis = ['sweep']: must be one of friction"),
    ("    terrains: [[flat]]\n" + GRID, "", "parts[0] (p).terrains: unknown preset ['flat']"),
    ("    terrains: [{flat: 1}]\n" + GRID, "", "parts[0] (p).terrains: unknown preset {'flat': 1}"),
    (POSITIONS + "    positions: {random: 1.0e+300}\n", "", "positions.random = 1e+300: must be an integer in 1 .. 1000000"),
    (POSITIONS + f"    positions: {{random: {BIG}}}\n", "", "positions.random = 99999999"),
    (POSITIONS + "    positions: {random: 1000000000}\n", "", "positions.random = 1000000000: must be an integer in 1 .. 1000000"),
    (POSITIONS + "    positions: {random: -3}\n", "", "positions.random = -3: must be an integer in 1 .. 1000000"),
    (POSITIONS + "    positions: {random: 2, seed: 1.0e+300}\n", "", "positions.seed = 1e+300: must be an integer in 0 .. 9223372036854775807"),
    (POSITIONS + "    positions: {random: 2, margin_m: 1.0e+300}\n", "", "positions.margin_m = 1e+300: leaves no room on the 2 m terrain"),
    ("    seeds: [1.0e+300]\n" + GRID, "", "seeds = 1e+300: must be an integer in 0 .. 9223372036854775807"),
    ("    seeds: [-1]\n" + GRID, "", "seeds = -1: must be an integer in 0 .. 9223372036854775807"),
    (f"    grid: {{contact.friction_mu: [{BIG}]}}\n", "", "grid.contact.friction_mu = [99999999"),
    ("    grid: {contact: {friction_mu: [0.5]}}\n", "", "grid.contact = {'friction_mu': [0.5]}: must be a non-empty list of values"),
    ("    grid: !!set {contact.friction_mu}\n", "", "grid: must be a mapping of config keys to non-empty lists of values"),
    ("    grid: []\n", "", "grid: must be a mapping of config keys to non-empty lists of values"),
    (f"    set: {{contact.friction_mu: {BIG}}}\n" + GRID.replace("contact.friction_mu", "brake.t_c_s"), "",
     "contact.friction_mu = 99999999"),
    (f"    positions: [[{BIG}, 0]]\n" + GRID, "", "positions[0] = 99999999"),
    ("    seeds: [" + ", ".join(map(str, range(1001))) + "]\n"
     "    grid: {contact.friction_mu: [" + ", ".join(f"0.{i:04d}" for i in range(1, 1001)) + "]}\n", "",
     "parts: 1001000 runs; a study holds at most 1000000"),
    (CONTROL + "    control: {targets_m: [1], methods: [[paper]]}\n", "", "control.methods: unknown method ['paper']"),
    (CONTROL + "    control: {targets_m: [1], methods: [{paper: 1}]}\n", "", "control.methods: unknown method {'paper': 1}"),
    (CONTROL + f"    control: {{targets_m: [{BIG}]}}\n", "", "control.targets_m = 99999999"),
    (CONTROL + "    control: {targets_m: [1], heading_seed: 1.0e+300}\n", "",
     "control.heading_seed = 1e+300: must be an integer in 0 .. 9223372036854775807"),
    (GRID, "output: \"out\\0put\"\n", "output = 'out\\x00put': must be a folder path"),
    (GRID, "config: \"takeoff\\0.yaml\"\n", "config = 'takeoff\\x00.yaml': must be the path of a ROS 2 parameter file"),
    (GRID, f"base: {{contact.friction_mu: {BIG}}}\n", "contact.friction_mu = 99999999"),
]


@pytest.mark.parametrize("part, top, words", BAD_VALUES, ids=[
    "analysis_list", "terrain_list", "terrain_mapping", "random_1e300", "random_past_floats", "random_1e9",
    "random_negative", "positions_seed_1e300", "margin_1e300", "seed_1e300", "seed_negative",
    "grid_past_floats", "grid_nested", "grid_set", "grid_list", "set_past_floats", "point_past_floats",
    "too_many_runs", "method_list", "method_mapping", "target_past_floats", "heading_seed_1e300",
    "output_nul", "config_nul", "base_past_floats"])
def test_bad_study_value_is_a_one_line_error_naming_the_key(tmp_path, capsys, no_runs, part, top, words):
    path = _study(tmp_path, part, top)
    out = tmp_path / "out"
    err = _one_line_error(capsys, ["study", str(path), "--out", str(out)])
    assert err.startswith(f"hop: {path}") and words in err, err
    assert len(err) < 400
    assert not out.exists()


# Study files with one or two values replaced by a bad one: every key, every kind of value.
_TEMPLATES = (
    {"name": "s", "description": "d", "output": "out/s", "base": {"brake.beta_rad_s2": 50.0},
     "parts": [{"name": "p", "analysis": "sweep", "terrains": ["flat"], "seeds": [0], "fit": "proportional",
                "set": {"brake.t_c_s": 0.05}, "grid": {"contact.friction_mu": [0.5, 0.6]}}]},
    {"name": "s", "parts": [{"name": "p", "analysis": "positions", "terrains": ["flat"],
                             "positions": {"random": 2, "seed": 1, "margin_m": 0.3}}]},
    {"name": "s", "parts": [{"name": "p", "analysis": "friction", "terrains": ["rocks_11_12cm"], "seeds": [1],
                             "positions": [[0.1, 0.2], [0.0, 0.1, 0.5]], "grid": {"contact.friction_mu": [0.4]}}]},
    {"name": "s", "parts": [{"name": "p", "analysis": "control", "terrains": ["flat"], "control": {
        "targets_m": [1.0, 2.0], "methods": ["paper"], "headings_rad": [0.0], "heading_seed": 0, "follow": "rest",
        "beta_trial_rad_s2": 20.0, "beta_max_rad_s2": 900.0, "g_m_s2": 0.0}}]},
)
#: Keys a template may lack, where a bad value can be added.
_ADDED = (("config",), ("base",), ("parts", 0, "seeds"), ("parts", 0, "set"), ("parts", 0, "grid"),
          ("parts", 0, "grid", "brake.t_c_s"), ("parts", 0, "positions"), ("parts", 0, "fit"),
          ("parts", 0, "control"), ("parts", 0, "analysis"), ("parts", 1))
_BAD = st.one_of(
    st.sampled_from([None, True, False, 0, -1, 1, 2, 10**9, 2**63, 10**400, -(10**400), 1e300, -1e300, 0.5,
                     float("nan"), float("inf"), "", "x", "a\0b", "flat", "random", "paper", "sweep",
                     [], [0], [1.0e300], [10**400], [[1, 2]], [[0.1, 0.2, 0.3, 0.4]], ["flat", "flat"], [{"a": 1}],
                     [None], list(range(1000)), "y" * 1000, {}, {"a": 1}, {"random": 10**9}, {"contact.friction_mu": [0.5]}, {"contact": {"x": 1}}]),
    st.lists(st.one_of(st.integers(-2, 2), st.floats(allow_nan=False, width=32), st.text(max_size=3)), max_size=3))


class _NoAliases(yaml.SafeDumper):
    def ignore_aliases(self, data):
        return True


def _paths(node, prefix=()):
    if prefix:
        yield prefix
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in children:
        yield from _paths(child, (*prefix, key))


def _put(document, path, value) -> None:
    """Set ``document[path...] = value`` where the path still leads somewhere (else nothing)."""
    node = document
    for key in path[:-1]:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(node, dict):
        node[path[-1]] = value
    elif isinstance(node, list) and isinstance(path[-1], int):
        (node.__setitem__(path[-1], value) if path[-1] < len(node) else node.append(value))


@st.composite
def _study_documents(draw):
    document = copy.deepcopy(draw(st.sampled_from(_TEMPLATES)))
    paths = [*_paths(document), *_ADDED]
    for _ in range(draw(st.integers(1, 2))):
        _put(document, draw(st.sampled_from(paths)), draw(_BAD))
    return document


@settings(derandomize=True, max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(document=_study_documents())
def test_any_study_file_loads_or_is_a_one_line_study_error(tmp_path_factory, document):
    path = tmp_path_factory.getbasetemp() / "property.yaml"
    path.write_text(yaml.dump(document, Dumper=_NoAliases))
    try:
        study = load_study(path)
    except StudyError as exc:
        message = str(exc)
        assert "\n" not in message and message.startswith(str(path)) and len(message) < 600, message
    else:
        assert 0 < len(study.runs) <= MAX_RUNS
