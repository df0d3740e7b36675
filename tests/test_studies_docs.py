"""docs/STUDIES.md's design section says what the code does: the pool's defaults, how levels are assigned
and how many participants cover a pool (simulated with the assignment code itself), the reveal choice,
the place time-out, the names the analysis uses and the Prolific URL the admin page gives."""

from __future__ import annotations

import random
import re
from collections import Counter
from pathlib import Path

import pytest

from server.api.routers.admin_pages import PROLIFIC_QUERY
from server.core.settings import Settings
from server.services.study_store import LEAVERS
from studies.assignment import pool_levels
from studies.export import COLUMNS
from studies.protocol import DEFAULT_PLACE_TIMEOUT_MIN, MAX_POOL, POOL_FACTOR, REVEALS, parse_protocol

DOC = (Path(__file__).resolve().parents[1] / "docs" / "STUDIES.md").read_text()
DESIGN = DOC[DOC.index("## Design and statistics"):DOC.index("## Exports and codebook")]


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def protocol(trials: str):
    return parse_protocol(f'slug = "doc"\nenv = "gaussian"\n[trials]\n{trials}\n')


def test_the_pool_defaults_are_the_protocols():
    design = flat(DESIGN)
    assert f"default {POOL_FACTOR} × `count`, at most {MAX_POOL}" in design
    p = protocol("count = 20")
    assert p.pool_size == POOL_FACTOR * 20 and p.n_trials == 20
    assert len(p.with_private_levels().trial_levels) == POOL_FACTOR * 20
    assert all(level >= 2**62 for level in p.with_private_levels().trial_levels)  # "the study range (2**62 ...)"
    assert "2**62 to 2**63" in design


def simulate(pool: int, count: int, participants: int) -> Counter:
    """Consents one after another, as take_place assigns them: the least played first (ties drawn by
    pool_levels' own system random source)."""
    levels = list(range(pool))
    plays: Counter = Counter()
    for _ in range(participants):
        plays.update(pool_levels(levels, plays, count))
    return plays


def coverage_rows() -> list[tuple[int, int]]:
    table = DESIGN[DESIGN.index("| participants | plays per level |"):]
    rows = []
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        people, plays = (cell.strip() for cell in line.strip("|").split("|"))
        rows.append((int(people), int(plays.split()[0])))
    return rows


def test_the_coverage_table_is_what_the_assignment_does():
    rows = coverage_rows()
    assert len(rows) >= 3
    count = 20
    pool = POOL_FACTOR * count  # "the shipped protocols (count = 20, default pool = 200)"
    assert f"`count = {count}`, default `pool = {pool}`" in flat(DESIGN)
    for people, plays in rows:
        counts = simulate(pool, count, people)
        assert set(counts.values()) == {plays} and len(counts) == pool, (people, Counter(counts.values()))
        assert plays == people * count // pool  # the doc's n × count / pool
    # "one full coverage takes pool / count participants"
    assert len(simulate(pool, count, pool // count)) == pool
    assert len(simulate(pool, count, pool // count - 1)) == pool - count  # one short leaves `count` unplayed


@pytest.mark.parametrize("pool,count", [(200, 20), (37, 5), (10, 3)])
def test_every_level_stays_within_one_play_and_a_leaver_is_made_up_first(pool, count):
    random.seed(pool)
    levels = list(range(pool))
    plays: Counter = Counter()
    taken = []
    for i in range(60):
        mine = pool_levels(levels, plays, count)
        assert len(set(mine)) == count
        plays.update(mine)
        taken.append(mine)
        spread = max(plays[level] for level in levels) - min(plays[level] for level in levels)
        assert spread <= 1, (i, spread)
        if i % 7 == 6:  # a participant leaves: its levels count as unplayed again
            plays.subtract(taken.pop(random.randrange(len(taken))))
            assert max(plays[v] for v in levels) - min(plays[v] for v in levels) <= 2  # "a gap of two"


def test_the_doc_names_who_gives_levels_back_as_the_code_does():
    design = flat(DESIGN)
    assert "have not withdrawn, declined, timed out or been excluded" in design
    assert {s.value for s in LEAVERS} == {"withdrawn", "declined", "timed_out"}


def test_the_reveal_choice_and_its_default():
    design = flat(DESIGN)
    assert protocol("count = 2").reveal == "never"
    assert '`"never"` (the default)' in design
    for reveal in REVEALS:
        assert f'`"{reveal}"`' in design
        assert protocol(f'count = 2\nreveal = "{reveal}"').reveal == reveal


def test_the_place_time_out_as_documented():
    design = flat(DESIGN)
    assert f"default {DEFAULT_PLACE_TIMEOUT_MIN:g} minutes, at most a week" in design
    assert protocol("count = 2\nplace_timeout_min = 10080").place_timeout_min == 7 * 24 * 60
    with pytest.raises(ValueError, match="place_timeout_min"):
        protocol("count = 2\nplace_timeout_min = 10081")
    assert f"{Settings().joins_per_client_per_minute} a minute by default" in design


def test_the_analysis_uses_columns_of_the_trials_table():
    formulas = re.findall(r"lmer\((.*?)data = trials\)", DESIGN)
    assert formulas
    names = set(re.findall(r"[a-z_]+", " ".join(formulas))) - {"condition", "family", "binomial"}
    assert names <= set(COLUMNS["trials"]), names - set(COLUMNS["trials"])
    assert "condition" in COLUMNS["trials"]


def test_the_prolific_url_is_the_admin_pages():
    assert f"/play/SLUG?{PROLIFIC_QUERY}" in DOC
