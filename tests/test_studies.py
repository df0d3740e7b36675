"""Study protocols, per-participant assignment, human metrics and exports (no server)."""

from __future__ import annotations

import json

import pytest

from studies import PROTOCOLS_DIR
from studies.analysis import TrialOutcome, human_summary
from studies.assignment import assign, completion_code, redirect_for
from studies.export import TABLES, to_csv, write_export
from studies.protocol import ProtocolError, load_protocol, parse_protocol
from vsearch_core.envs.specs import TEST_LEVEL_START

MINIMAL = """
slug = "mini"
env = "gaussian"
[trials]
levels = [1000000000, 1000000001, 1000000002, 1000000003]
"""


@pytest.mark.parametrize("path", sorted(PROTOCOLS_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_protocols_are_valid(path):
    protocol, _ = load_protocol(path)
    assert protocol.slug == path.stem
    assert all(level >= TEST_LEVEL_START for level in protocol.trial_levels)
    assert all(level < TEST_LEVEL_START for level in protocol.practice_levels + protocol.example_levels)
    assert not protocol.visited_aid  # the thesis ran without the aid


def test_demo_protocol_shape():
    demo, _ = load_protocol(PROTOCOLS_DIR / "demo.toml")
    assert demo.env == "gaussian" and 1 <= len(demo.practice_levels) <= 2 and len(demo.trial_levels) == 3
    assert demo.questionnaire and demo.completion_code


def test_defaults():
    p = parse_protocol(MINIMAL)
    assert p.grid == (10, 10) and p.randomise_trials and not p.visited_aid and p.n_examples == 3
    assert p.practice_levels == [] and p.questionnaire == []
    assert p.to_dict()["grid"] == [10, 10]


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace('slug = "mini"', 'slug = "Bad Slug"'), "slug"),
    (lambda t: t.replace('env = "gaussian"', 'env = "nope"'), "unknown env"),
    (lambda t: t.replace("1000000000,", "5,"), "training level"),
    (lambda t: t + "[practice]\nlevels = [1000000009]\n", "test level"),
    (lambda t: t.replace("1000000001", "1000000000"), "twice"),
    (lambda t: 'grid = "big"\n' + t, "grid must be"),
    (lambda t: t.replace('env = "gaussian"', 'env = "gaussian"\ngrid = [40, 40]'), "out of range"),
    (lambda t: t.replace('env = "gaussian"', 'env = "gaussian"\ncolour = 1'), "unknown protocol keys"),
    (lambda t: t + '[[questionnaire]]\nid = "q"\ntext = "?"\nkind = "likert"\n', "options"),
    (lambda t: t + '[[questionnaire]]\nid = "q"\ntext = "?"\nkind = "essay"\n', "kind"),
    (lambda t: t.replace('env = "gaussian"', 'env = "gaussian"\nredirect_url = "javascript:alert(1)"'), "redirect_url"),
    (lambda t: "not = [toml", "TOML"),
])
def test_bad_protocols_are_refused_clearly(edit, words):
    with pytest.raises(ProtocolError, match=words):
        parse_protocol(edit(MINIMAL))


def test_assignment_is_a_stable_permutation_per_seed():
    p = parse_protocol(MINIMAL)
    a, b = assign(p, 123), assign(p, 123)
    assert a == b and sorted(a.trials) == p.trial_levels
    assert len({tuple(assign(p, s).trials) for s in range(20)}) > 1
    fixed = parse_protocol(MINIMAL.replace("[trials]", "[trials]\nrandomise = false"))
    assert assign(fixed, 1).trials == fixed.trial_levels


def test_completion_codes_and_redirects():
    p = parse_protocol(MINIMAL)
    codes = {completion_code(p) for _ in range(5)}
    assert len(codes) == 5 and all(len(c) == 10 for c in codes)
    fixed = parse_protocol(MINIMAL.replace('env = "gaussian"', 'env = "gaussian"\ncompletion_code = "C1"\n'
                                                               'redirect_url = "https://x.test/done?cc={code}"'))
    assert completion_code(fixed) == "C1" and redirect_for(fixed, "C1") == "https://x.test/done?cc=C1"
    assert redirect_for(p, "x") is None


def test_human_summary_is_one_run_per_participant():
    trials = [TrialOutcome("a", True, 20, 10), TrialOutcome("a", True, 10, 10),
              TrialOutcome("b", True, 40, 10), TrialOutcome("b", False, 1000, 12)]
    row = human_summary("gaussian", trials, n_trials=2)
    assert row["agent"] == "human" and row["runs"] == 2 and row["episodes"] == 2
    # a: SPL (0.5 + 1)/2 = 0.75, length 15; b: SPL 0.25/2 = 0.125, success 0.5, length 40
    assert row["spl"]["mean"] == pytest.approx((0.75 + 0.125) / 2)
    assert row["success"]["mean"] == pytest.approx(0.75)
    assert row["length"]["mean"] == pytest.approx(27.5)
    assert set(row) == {"env", "agent", "episodes", "runs", "spl", "success", "length"}
    assert human_summary("gaussian", [], 2) is None


def test_exports_write_every_table(tmp_path):
    tables = {"participants": [{"participant_id": "p1", "answers": {"q": "x"}}],
              "episodes": [{"episode_id": "e1", "target_cells": [[1, 2]]}], "steps": [], "events": []}
    csv = to_csv("participants", tables["participants"])
    assert csv.splitlines()[0].startswith("participant_id,pid") and '"{""q"":""x""}"' in csv
    paths = write_export(tmp_path, "s", tables, "csv")
    assert [p.name for p in paths] == [f"s-{t}.csv" for t in TABLES]
    (path,) = write_export(tmp_path, "s", tables, "json")
    assert json.loads(path.read_text())["episodes"][0]["target_cells"] == [[1, 2]]
    with pytest.raises(ValueError):
        to_csv("nope", [])
