"""Study protocols, per-participant assignment, human metrics and exports (no server)."""

from __future__ import annotations

import json

import pytest

from studies import PROTOCOLS_DIR
from studies.analysis import TrialOutcome, human_summary
from studies.assignment import assign, completion_code, pool_levels
from studies.export import TABLES, to_csv, write_export
from studies.protocol import ProtocolError, load_protocol, parse_protocol
from vsearch_core.envs.specs import STUDY_LEVEL_START, TEST_LEVEL_START

S = STUDY_LEVEL_START  # trial levels come from the private study range
MINIMAL = """
slug = "mini"
env = "gaussian"
[trials]
levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]
"""


@pytest.mark.parametrize("path", sorted(PROTOCOLS_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_protocols_are_valid(path):
    protocol, _ = load_protocol(path)
    assert protocol.slug == path.stem
    assert protocol.trial_count and not protocol.trial_levels  # drawn privately when the study is created
    assert protocol.pool == 10 * protocol.n_trials and protocol.reveal == "never"  # a pool no scout can answer
    drawn = protocol.with_private_levels().trial_levels
    assert len(set(drawn)) == protocol.pool and all(level >= STUDY_LEVEL_START for level in drawn)
    assert all(level < TEST_LEVEL_START for level in protocol.practice_levels + protocol.example_levels)
    assert not protocol.visited_aid  # the thesis ran without the aid


def test_demo_protocol_shape():
    demo, _ = load_protocol(PROTOCOLS_DIR / "demo.toml")
    assert demo.env == "gaussian" and 1 <= len(demo.practice_levels) <= 2 and demo.n_trials == 3
    assert demo.questionnaire and demo.completion_code
    assert demo.preview  # the demo's data never count toward the human rows


def test_defaults():
    p = parse_protocol(MINIMAL)
    assert p.grid == (10, 10) and p.randomise_trials and not p.visited_aid and p.n_examples == 3
    assert p.practice_levels == [] and p.questionnaire == []
    assert p.to_dict()["grid"] == [10, 10]


@pytest.mark.parametrize("edit, words", [
    (lambda t: t.replace('slug = "mini"', 'slug = "Bad Slug"'), "slug"),
    (lambda t: t.replace('env = "gaussian"', 'env = "nope"'), "unknown env"),
    (lambda t: t.replace("4611686018427387904,", "5,"), "training level"),
    (lambda t: t.replace("4611686018427387904,", "1000000000,"), "public test level"),
    (lambda t: t.replace("levels = [", "count = 5\nlevels = ["), "more than the 4 levels"),
    (lambda t: t.replace("levels = [", "pool = 8\nlevels = ["), "the list is the pool"),
    (lambda t: t.replace("levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]",
                         "count = 3\npool = 2"), "trials.pool"),
    (lambda t: t.replace("levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]",
                         "count = 3\npool = 2001"), "2000"),
    (lambda t: t.replace("[trials]", '[trials]\nreveal = "later"'), "reveal"),
    (lambda t: t.replace("[trials]", "[trials]\nplace_timeout_min = 0"), "place_timeout_min"),
    (lambda t: t.replace("[trials]", "[trials]\nstep_limit = 0"), "step_limit"),
    (lambda t: t.replace("[trials]", "[trials]\ntime_limit_s = -5"), "time_limit_s"),
    (lambda t: 'withdraw = "forget"\n' + t, "withdraw"),
    (lambda t: 'max_participants = 0\n' + t, "max_participants"),
    (lambda t: 'decline_code = "no spaces"\n' + t, "decline_code"),
    (lambda t: t + '[[conditions]]\nname = "only"\n', "2 to"),
    (lambda t: t + '[[conditions]]\nname = "a"\n[[conditions]]\nname = "a"\n', "unique"),
    (lambda t: t + '[[conditions]]\nname = "a"\ncolour = 1\n[[conditions]]\nname = "b"\n', "unknown keys"),
    (lambda t: 'visited_aid = true\n' + t + '[[conditions]]\nname = "a"\n[[conditions]]\nname = "b"\n', "per condition"),
    (lambda t: t + '[[comprehension]]\nid = "c"\ntext = "?"\noptions = ["x", "y"]\nanswer = "z"\n', "answer"),
    (lambda t: t + '[[comprehension]]\nid = "c"\ntext = "?"\noptions = ["x"]\nanswer = "x"\n', "two"),
    (lambda t: t + "[practice]\nlevels = [1000000009]\n", "test level"),
    (lambda t: t.replace("4611686018427387905", "4611686018427387904"), "twice"),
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
    assert completion_code(fixed) == "C1" and fixed.redirect_url == "https://x.test/done?cc={code}"
    assert p.redirect_url is None  # the session fills {code} in (tests/test_study_controls.py)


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
    header, row = csv.splitlines()
    assert header.startswith("participant_id,pid") and header.endswith(",q_q") and row.endswith(",x")
    paths = write_export(tmp_path, "s", tables, "csv")
    assert [p.name for p in paths] == [f"s-{t}.csv" for t in TABLES] + ["s-codebook.md", "s-codebook.csv"]
    path, *_ = write_export(tmp_path, "s", tables, "json")
    assert json.loads(path.read_text())["episodes"][0]["target_cells"] == [[1, 2]]
    with pytest.raises(ValueError):
        to_csv("nope", [])


def test_private_trial_levels_are_drawn_once_and_kept():
    p = parse_protocol(MINIMAL.replace("levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]", "count = 5"))
    assert p.trial_levels == [] and p.n_trials == 5 and p.pool == 50  # a pool of 10 x count by default
    a, b = p.with_private_levels(), p.with_private_levels()
    assert len(set(a.trial_levels)) == 50 and a.trial_levels != b.trial_levels  # a secret draw per study
    assert a.n_trials == 5 and a.pool == 50
    assert all(level >= STUDY_LEVEL_START for level in a.trial_levels)
    again = type(a).from_dict(a.to_dict())
    assert again == a and again.with_private_levels() == a  # stored, then never drawn again


def test_pools_explicit_and_drawn():
    listed = "levels = [4611686018427387904, 4611686018427387905, 4611686018427387906, 4611686018427387907]"
    every = parse_protocol(MINIMAL)
    assert every.n_trials == every.pool == 4 and every.trial_count == 0  # a list alone: everyone plays all of it
    some = parse_protocol(MINIMAL.replace(listed, "count = 2\n" + listed))
    assert some.n_trials == 2 and some.pool == 4 and some.trial_levels == every.trial_levels
    assert assign(some, 1).trials == []  # nothing before consent assigns the participant's own levels
    assert sorted(assign(some, 1, [4611686018427387906, 4611686018427387904]).trials) == [
        4611686018427387904, 4611686018427387906]
    drawn = parse_protocol(MINIMAL.replace(listed, 'count = 4\npool = 12\nreveal = "end"\nplace_timeout_min = 0.5'))
    assert (drawn.pool, drawn.n_trials, drawn.reveal, drawn.place_timeout_min) == (12, 4, "end", 0.5)
    assert len(drawn.with_private_levels().trial_levels) == 12


def test_pool_assignment_keeps_every_level_within_one_play():
    """Least played first, ties at random: after any number of participants, plays differ by at most one,
    and a participant never gets a level twice."""
    from collections import Counter

    pool = list(range(100, 150))
    plays: Counter = Counter()
    for n in range(1, 31):
        mine = pool_levels(pool, plays, 7)
        assert len(set(mine)) == 7
        plays.update(mine)
        assert max(plays[v] for v in pool) - min(plays[v] for v in pool) <= 1, n
    assert len({tuple(sorted(pool_levels(pool, Counter(), 7))) for _ in range(20)}) > 1  # ties: at random
    # two participants in a row never share a level until the pool is covered (50 // 7 = 7 of them)
    plays = Counter()
    seen: list[set] = []
    for _ in range(7):
        mine = set(pool_levels(pool, plays, 7))
        assert not any(mine & earlier for earlier in seen)
        seen.append(mine)
        plays.update(mine)


def test_study_controls_parse():
    text = MINIMAL.replace("[trials]", "[trials]\nstep_limit = 50\ntime_limit_s = 90") + """
[[conditions]]
name = "aid"
visited_aid = true
[[conditions]]
name = "plain"
[[comprehension]]
id = "space"
text = "Space?"
options = ["moves", "marks"]
answer = "marks"
"""
    p = parse_protocol('preview = true\nmax_participants = 20\nwithdraw = "mark"\ndecline_code = "NO1"\n'
                       'screen_out_code = "SO1"\nfullscreen = true\n' + text)
    assert p.screen_out_code == "SO1" and p.fullscreen
    assert p.step_limit == 50 and p.time_limit_s == 90.0 and p.preview and p.max_participants == 20
    assert p.withdraw == "mark" and p.decline_code == "NO1"
    assert [c.name for c in p.conditions] == ["aid", "plain"]
    assert p.condition("aid").visited_aid and not p.condition("plain").visited_aid
    assert p.comprehension[0].answer == "marks"
    assert type(p).from_dict(p.to_dict()) == p


def test_old_stored_protocols_still_load():
    old = parse_protocol(MINIMAL).to_dict()
    for key in ("trial_count", "step_limit", "conditions", "comprehension", "preview", "withdraw"):
        old.pop(key)
    p = type(parse_protocol(MINIMAL)).from_dict(old)
    assert p.n_trials == 4 and p.withdraw == "delete" and not p.preview and p.conditions == []


@pytest.mark.parametrize("env", ["gaussian", "terrain"])
def test_the_empty_example_view_is_a_likely_looking_place(env):
    """The instructions' view without a target shows the env's cue: the bluest cell, or the most wooded."""
    import cv2
    import numpy as np

    from server.api.routers.studies import _example_views
    from studies.protocol import DEFAULT_EXAMPLE_START
    from vsearch_core.envs.specs import make_spec
    from vsearch_core.scenes.terrain import TREE_RGB

    spec = make_spec(env, None)
    views = {k: cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[..., ::-1]
             for k, png in _example_views(env, spec.grid, DEFAULT_EXAMPLE_START).items()}
    red = lambda img: int(((img[..., 0] > 180) & (img[..., 1] < 80) & (img[..., 2] < 80)).sum())  # noqa: E731
    assert red(views["target"]) > 20 and red(views["empty"]) == 0
    scene = spec.generate(DEFAULT_EXAMPLE_START)
    cells = [scene.views[r, c] for r in range(spec.grid[0]) for c in range(spec.grid[1])
             if (r, c) not in {tuple(int(v) for v in t) for t in scene.target_cells}]
    if env == "terrain":
        trees = lambda img: int(np.all(img == TREE_RGB, axis=-1).sum())  # noqa: E731
        assert trees(views["empty"]) == max(trees(v) for v in cells) > 0
    else:
        assert views["empty"].mean() == min(v.mean() for v in cells)
