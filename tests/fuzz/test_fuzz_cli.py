"""Property tests: whatever a user types, `hop takeoff` and `hop config` keep the CLI's contract.

Each example runs the command in-process (``hop_sim.cli.main``) and must end in exactly one
of: exit 0 with a physically valid take-off (finite ``v_h`` and ``theta_h``, ``theta_h > 0``,
``v_h`` within ``validity.speed_bound`` of the configured start), exit 2 with one line
``hop: ...`` naming the offending key or option, or exit 1 with the run's failure named (in
``--json`` output, ``ok: false`` with its ``error``). Never a traceback, never an exception out
of ``main``, never a warning printed past the one line, never longer than the deadline.

Budgets: the CI budget runs in ``make test``; ``make fuzz`` runs ten times as many random
examples and prints the outcome counts of every test.
"""

from __future__ import annotations

import json
import math
from collections import Counter

import pytest
import yaml
from fuzz_outcomes import BAD_INPUT, RUN_FAILED, VALID, classify, fuzz_settings, report, run_hop
from hypothesis import example, given
from hypothesis import strategies as st

from hop_sim import config, scenario
from hop_sim.model.gravity import BODIES
from hop_sim.model.rockfield import PRESETS
from hop_sim.sim.validity import speed_bound

# Every take-off is capped at this many right-hand-side evaluations (unless the example draws
# the key itself), so a stiff or slow configuration ends as a failed run within the deadline.
RHS_CAP = "integrator.max_rhs_evaluations=5000"
KEYS = list(config.DEFAULTS)
UNKNOWN_KEYS = ["rover.mass", "rover.edge", "contact.mu", "brake.pair.x", "rover", "gravity.", ".rover.mass_kg",
                "terrain..preset", "Rover.mass_kg", "rover.mass_kg ", "rövér.mass_kg", "x" * 300, "="]
JUNK_TEXT = ["", " ", "0", "-0.0", "-1", "1", "1e300", "-1e300", "5e-324", "1e-300", "99999999999999999999999999",
             ".nan", "nan", ".inf", "-.inf", "inf", "true", "false", "null", "~", "abc", "[1, 2", "{a: 1}",
             "*alias", "&a 1", "!!python/object:os.system", "!!python/name:os.system", "!!binary aGVsbG8=",
             "!!float 1", "!!int 7", "[]", "[1, 2, 3]", "[[1, 2], [3]]", "{}", "[.nan, 1, 2]", "héllo", "😀",
             "0x10", "0o17", "1_000", "2026-01-01", "'0.3'", '"0.3"', "- 1\n- 2", "a: b: c", "\x00", "\t1",
             "[" * 200 + "]" * 200, "1" * 4000,
             # Past Python's 4300-digit int-from-text limit, and tags PyYAML cannot construct.
             "1" * 5000, "!!int x", "!!float x"]
HUGE_INTEGER = "1" * 5000
CHOICES = {"gravity.model": ["uniform", "point_mass"], "gravity.body": ["none", *BODIES],
           "brake.pair": ["x", "y", "z"], "start.placement": ["settled", "placed"],
           "integrator.method": ["LSODA", "BDF", "Radau", "RK45", "DOP853"],
           "terrain.preset": ["flat"] * 20 + [name for name in PRESETS if name != "flat"],
           "terrain.shapes": ["sphere", "cube", "cube,sphere", "tetrahedron,octahedron", "teapot", ""]}


def _yaml_float(x: float) -> str:
    if math.isnan(x):
        return ".nan"
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    return repr(x)


def _perturbed(default: float) -> st.SearchStrategy[str]:
    """Numbers near the default (to reach valid runs), at its edges, and anywhere."""
    factors = st.sampled_from([0.0, -1.0, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e-3])
    near = factors.map(lambda f: _yaml_float(default * f if default else f))
    anywhere = st.floats(allow_nan=True, allow_infinity=True).map(_yaml_float)
    integers = st.integers(min_value=-(2**70), max_value=2**70).map(str)
    return st.one_of(near, anywhere, integers)


def _values_for(key: str) -> st.SearchStrategy[str]:
    """The text of a ``--set key=...`` value: the key's own kind of value, perturbed, or junk."""
    default = config.DEFAULTS.get(key)
    junk = st.one_of(st.sampled_from(JUNK_TEXT), st.text(max_size=30))
    if key in CHOICES:
        own = st.sampled_from(CHOICES[key])
    elif isinstance(default, list):
        item = st.floats(allow_nan=True, allow_infinity=True, width=32).map(_yaml_float)
        own = st.one_of(st.lists(item, max_size=12).map(lambda xs: "[" + ", ".join(xs) + "]"),
                        st.sampled_from(["[0.01, 0, 0]", "[1, 1, 1]", "[0.2, 0.3, 0.4]", "[0, 0, 0]"]))
    elif isinstance(default, (int, float)):
        own = _perturbed(float(default))
    else:
        own = st.text(max_size=20)
    return st.one_of(own, own, junk)


def one_line_text(max_size: int) -> st.SearchStrategy[str]:
    """Random text, line breaks included (an error must still be one line)."""
    return st.text(max_size=max_size)


@st.composite
def overrides(draw) -> list[str]:
    """One to four ``--set`` texts, mostly known keys, now and then an unknown one or random
    text."""
    count = draw(st.integers(min_value=1, max_value=4))
    texts = []
    for _ in range(count):
        key = draw(st.one_of(st.sampled_from(KEYS), st.sampled_from(KEYS), st.sampled_from(KEYS),
                             st.sampled_from(UNKNOWN_KEYS)))
        texts.append(f"{key}={draw(_values_for(key))}")
    if draw(st.integers(min_value=0, max_value=9)) == 0:
        texts.append(f"{draw(one_line_text(20))}={draw(st.sampled_from(JUNK_TEXT))}")
    return texts


def check_takeoff(argv: list[str], counts: Counter, config_file=None, sets=(), notes=()) -> None:
    """Run ``hop takeoff`` with ``argv``, assert the contract and count its outcome; an exit 0
    must be a valid take-off of the configuration the command was given."""
    ended = run_hop(argv)
    outcome = classify(ended, notes)
    if outcome == BAD_INPUT:
        assert ended.stderr.splitlines()[-1] != "hop: ", ended.describe()
    if outcome in (VALID, RUN_FAILED) and ended.stdout:
        summary = json.loads(ended.stdout)
        if outcome == RUN_FAILED:
            assert summary["ok"] is False and summary["error"], ended.describe()
        else:
            assert summary["ok"] is True, ended.describe()
            _assert_valid_takeoff(summary, config_file, sets, ended)
    counts[outcome] += 1


def _assert_valid_takeoff(summary: dict, config_file, sets, ended) -> None:
    takeoff = summary["takeoff"]
    v_h, theta_deg = takeoff["v_h_m_s"], takeoff["theta_h_deg"]
    assert math.isfinite(v_h) and math.isfinite(theta_deg), ended.describe()
    assert theta_deg > 0.0, ended.describe()
    built = scenario.build(config.load(config_file, sets))
    sim = built.simulation
    bound = speed_bound(sim.model, sim.gravity, built.start_state(), built.brake, sim.hull_radius_m)
    assert 0.0 <= v_h <= bound, f"{ended.describe()}\nbound {bound}"


SET_COUNTS: Counter = Counter()


@fuzz_settings(150, deadline_ms=10000)
@given(overrides())
@example(["rover.mass_kg=20.0"])
@example(["contact.friction_mu=0.3", "brake.pair=x"])
def _fuzz_takeoff_set(texts: list[str]) -> None:
    sets = [RHS_CAP, *texts]
    check_takeoff(["takeoff", "--json", *(f"--set={text}" for text in sets)], SET_COUNTS, sets=sets)


def test_takeoff_with_random_set_values_is_a_valid_run_or_one_line_naming_the_input():
    """``hop takeoff --json --set KEY=VALUE`` (one to four, known and unknown keys, values of
    each key's kind perturbed and YAML junk). Every run is capped at ``RHS_CAP`` evaluations
    unless the example sets that key itself; nothing else is left out."""
    SET_COUNTS.clear()
    _fuzz_takeoff_set()
    report("takeoff --set", SET_COUNTS)
    assert SET_COUNTS[VALID] > 0 and SET_COUNTS[BAD_INPUT] > 0


CONFIG_KEY_COUNTS: Counter = Counter()


@fuzz_settings(300, deadline_ms=2000)
@given(st.one_of(st.sampled_from(KEYS + list(config.SECTIONS) + UNKNOWN_KEYS),
                 one_line_text(40)))
def _fuzz_config_key(text: str) -> None:
    ended = run_hop(["config", text])
    outcome = classify(ended)
    assert outcome != RUN_FAILED, ended.describe()
    if outcome == VALID:
        assert ended.stdout.strip(), ended.describe()
    CONFIG_KEY_COUNTS[outcome] += 1


def test_config_with_random_key_text_describes_it_or_is_one_line():
    """``hop config TEXT`` with keys, sections, near misses and random text, line breaks
    included (text that starts with ``-`` argparse takes for an option)."""
    CONFIG_KEY_COUNTS.clear()
    _fuzz_config_key()
    report("config KEY", CONFIG_KEY_COUNTS)
    assert CONFIG_KEY_COUNTS[VALID] > 0 and CONFIG_KEY_COUNTS[BAD_INPUT] > 0


@pytest.mark.parametrize("key", KEYS)
def test_every_key_at_its_default_is_a_valid_takeoff(key):
    """Anchor for the property test: each key set to its own default gives the default run."""
    value = config.DEFAULTS[key]
    text = f"{key}={yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...').strip()}"
    counts: Counter = Counter()
    check_takeoff(["takeoff", "--json", f"--set={text}"], counts, sets=[text])
    assert counts == Counter({VALID: 1})


def test_set_value_of_an_integer_over_4300_digits_is_one_line():
    ended = run_hop(["takeoff", "--json", f"--set=terrain.preset={HUGE_INTEGER}"])
    assert classify(ended) == BAD_INPUT


def test_config_file_value_of_an_integer_over_4300_digits_is_one_line(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(f"rover:\n  mass_kg: {HUGE_INTEGER}\n")
    ended = run_hop(["takeoff", "--json", "--config", str(path)])
    assert classify(ended) == BAD_INPUT




def test_a_key_with_a_newline_is_one_line():
    ended = run_hop(["config", "a\nb"])
    assert classify(ended) == BAD_INPUT


def test_a_set_key_with_a_newline_is_one_line():
    ended = run_hop(["takeoff", "--json", "--set=rover.ma\nss_kg=1"])
    assert classify(ended) == BAD_INPUT


def test_a_stiff_run_prints_no_integrator_warning():
    ended = run_hop(["takeoff", "--json", f"--set={RHS_CAP}", "--set=contact.friction_mu=99999999999999999999999999"])
    assert not ended.warnings, ended.warnings


_scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-(2**70), max_value=2**70),
                     st.booleans(), st.none(), st.text(max_size=10), st.sampled_from(JUNK_TEXT[:40]))
_trees = st.recursive(_scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)


@st.composite
def config_files(draw) -> bytes:
    """A parameter file's bytes: nested mappings of known keys to values of any kind, random
    mappings, deep nesting, binary junk, or UTF-16 text."""
    kind = draw(st.sampled_from(["keys", "keys", "keys", "tree", "deep", "binary", "utf16"]))
    if kind == "binary":
        return draw(st.binary(max_size=200))
    if kind == "deep":
        depth = draw(st.integers(min_value=1, max_value=3000))
        return ("a:\n" + "".join(" " * (i + 1) + "- " for i in range(min(depth, 40))) + "[" * depth + "]" * depth).encode()
    if kind == "tree":
        text = yaml.safe_dump(draw(_trees))
    else:
        flat = draw(st.dictionaries(st.sampled_from(KEYS + UNKNOWN_KEYS[:4]),
                                    st.one_of(_scalars, _trees, st.sampled_from([config.DEFAULTS[k] for k in KEYS])),
                                    max_size=4))
        tree: dict = {}
        for key, value in flat.items():
            *sections, leaf = key.split(".")
            node = tree
            for section in sections:
                node = node.setdefault(section, {}) if isinstance(node.get(section, {}), dict) else {}
            node[leaf] = value
        text = yaml.safe_dump(tree, allow_unicode=True)
    return text.encode("utf-16") if kind == "utf16" else text.encode()


FILE_COUNTS: Counter = Counter()


def test_takeoff_with_a_random_config_file_is_a_valid_run_or_one_line(tmp_path):
    """``hop takeoff --json --config FILE`` with ``config_files`` content, always with the
    ``RHS_CAP`` override (integers past 4300 digits: ``test_config_file_value_of_an_integer_over_4300_digits_is_one_line``)."""
    FILE_COUNTS.clear()
    path = tmp_path / "params.yaml"

    @fuzz_settings(150, deadline_ms=10000)
    @given(config_files())
    def fuzz(content: bytes) -> None:
        path.write_bytes(content)
        argv = ["takeoff", "--json", "--config", str(path), f"--set={RHS_CAP}"]
        check_takeoff(argv, FILE_COUNTS, config_file=path, sets=[RHS_CAP], notes=(f"hop: {path}: not used",))

    fuzz()
    report("takeoff --config FILE", FILE_COUNTS)
    assert FILE_COUNTS[VALID] > 0 and FILE_COUNTS[BAD_INPUT] > 0




@pytest.mark.parametrize("value", ["!!int x", "!!float x"])
def test_set_value_tagged_as_a_number_it_is_not_is_one_line(value):
    ended = run_hop(["takeoff", "--json", f"--set=gravity.model={value}"])
    assert classify(ended) == BAD_INPUT


def test_config_file_value_tagged_as_a_number_it_is_not_is_one_line(tmp_path):
    path = tmp_path / "tagged.yaml"
    path.write_text("gravity:\n  model: !!int x\n")
    ended = run_hop(["takeoff", "--json", "--config", str(path)])
    assert classify(ended) == BAD_INPUT


@pytest.mark.parametrize("argv", [["config", "-x"], ["takeoff", "--bogus"]])
def test_an_unknown_option_is_one_line(argv):
    ended = run_hop(argv)
    assert classify(ended) == BAD_INPUT
