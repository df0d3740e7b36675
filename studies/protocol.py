"""Load and validate a study protocol: a TOML file that fixes everything a participant sees.

```toml
slug = "demo"                 # URL name: /play/demo
title = "..."
env = "gaussian"
grid = [10, 10]               # optional; the env's default grid otherwise
n_examples = 3                # full example scenes shown in the instructions
example_levels = [...]        # optional; training levels (default 500000, 500001, ...)
visited_aid = false           # the visited-cells aid (off in the thesis)
completion_code = "ABC123"    # shown at the end; a random code per participant if left out
redirect_url = "https://..."  # optional; "{code}" is replaced by the completion code
consent_html = "..."
instructions_html = "..."

[practice]
levels = [11, 12]             # training levels, played first with feedback
randomise = false

[trials]
levels = [1000000000, ...]    # held-out test levels
randomise = true              # order shuffled per participant with a stored seed

[[questionnaire]]
id = "strategy"
text = "How did you search?"
kind = "text"                 # text | likert | choice
options = ["..."]             # likert and choice only
```
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from vsearch_core.envs.specs import TEST_LEVEL_START, SpecError, check_level, make_spec

SLUG_RE = re.compile(r"^[a-z0-9][a-z0-9-]{0,62}$")
QUESTION_KINDS = ("text", "likert", "choice")
DEFAULT_EXAMPLE_START = 500_000
MAX_LEVELS = 200
MAX_TEXT = 20_000


class ProtocolError(ValueError):
    """A protocol that cannot be run; the message names the bad field."""


@dataclass(frozen=True)
class Question:
    id: str
    text: str
    kind: str = "text"
    options: list[str] | None = None
    required: bool = False


@dataclass(frozen=True)
class Protocol:
    slug: str
    title: str
    env: str
    grid: tuple[int, int]
    practice_levels: list[int]
    trial_levels: list[int]
    example_levels: list[int]
    randomise_practice: bool = False
    randomise_trials: bool = True
    visited_aid: bool = False
    completion_code: str | None = None
    redirect_url: str | None = None
    consent_html: str = ""
    instructions_html: str = ""
    questionnaire: list[Question] = field(default_factory=list)

    @property
    def n_examples(self) -> int:
        return len(self.example_levels)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["grid"] = list(self.grid)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Protocol":
        d = dict(d)
        d["grid"] = tuple(d["grid"])
        d["questionnaire"] = [Question(**q) for q in d.get("questionnaire", [])]
        return cls(**d)


def _str(raw: dict, key: str, default: str | None = None, *, limit: int = MAX_TEXT) -> str | None:
    value = raw.get(key, default)
    if value is None:
        return None
    if not isinstance(value, str):
        raise ProtocolError(f"{key} must be a string")
    if len(value) > limit:
        raise ProtocolError(f"{key} is longer than {limit} characters")
    return value


def _bool(raw: dict, key: str, default: bool) -> bool:
    value = raw.get(key, default)
    if not isinstance(value, bool):
        raise ProtocolError(f"{key} must be true or false")
    return value


def _levels(raw: Any, where: str, *, test: bool) -> list[int]:
    if not isinstance(raw, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in raw):
        raise ProtocolError(f"{where} must be a list of integer levels")
    if len(raw) > MAX_LEVELS:
        raise ProtocolError(f"{where} has {len(raw)} levels; at most {MAX_LEVELS}")
    for v in raw:
        try:
            check_level(v)
        except SpecError as err:
            raise ProtocolError(f"{where}: {err}") from None
        if test and v < TEST_LEVEL_START:
            raise ProtocolError(f"{where}: level {v} is a training level; trials use held-out test levels (>= {TEST_LEVEL_START})")
        if not test and v >= TEST_LEVEL_START:
            raise ProtocolError(f"{where}: level {v} is a test level; practice and examples use training levels (< {TEST_LEVEL_START})")
    if len(set(raw)) != len(raw):
        raise ProtocolError(f"{where} lists a level twice")
    return [int(v) for v in raw]


def _question(raw: Any, i: int) -> Question:
    where = f"questionnaire[{i}]"
    if not isinstance(raw, dict):
        raise ProtocolError(f"{where} must be a table with id, text and kind")
    qid = raw.get("id")
    if not isinstance(qid, str) or not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", qid):
        raise ProtocolError(f"{where}.id must be 1-64 letters, digits, '_' or '-'")
    text = _str(raw, "text", "")
    if not text:
        raise ProtocolError(f"{where}.text is required")
    kind = raw.get("kind", "text")
    if kind not in QUESTION_KINDS:
        raise ProtocolError(f"{where}.kind must be one of {', '.join(QUESTION_KINDS)}, got {kind!r}")
    options = raw.get("options")
    if kind == "text":
        if options is not None:
            raise ProtocolError(f"{where}: a text question takes no options")
    else:
        if not isinstance(options, list) or len(options) < 2 or not all(isinstance(o, str) for o in options):
            raise ProtocolError(f"{where}: a {kind} question needs a list of at least two string options")
    unknown = set(raw) - {"id", "text", "kind", "options", "required"}
    if unknown:
        raise ProtocolError(f"{where}: unknown keys {', '.join(sorted(unknown))}")
    return Question(id=qid, text=text, kind=kind, options=options, required=_bool(raw, "required", False))


TOP_KEYS = {
    "slug", "title", "env", "grid", "n_examples", "example_levels", "visited_aid", "completion_code",
    "redirect_url", "consent_html", "instructions_html", "practice", "trials", "questionnaire",
}


def parse_protocol(text: str) -> Protocol:
    """Validate TOML protocol text; raises ProtocolError with a clear message."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ProtocolError(f"the protocol is not valid TOML: {err}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ProtocolError("the protocol is nested too deeply to be a study protocol") from None
    unknown = set(raw) - TOP_KEYS
    if unknown:
        raise ProtocolError(f"unknown protocol keys: {', '.join(sorted(unknown))}")
    slug = raw.get("slug")
    if not isinstance(slug, str) or not SLUG_RE.fullmatch(slug):
        raise ProtocolError("slug must be 1-63 lower-case letters, digits or '-', starting with a letter or digit")
    env = raw.get("env")
    if not isinstance(env, str):
        raise ProtocolError("env is required (gaussian, terrain or camera)")
    grid = raw.get("grid")
    if grid is not None and not (
        isinstance(grid, list) and len(grid) == 2 and all(isinstance(g, int) and not isinstance(g, bool) for g in grid)
    ):
        raise ProtocolError("grid must be [rows, cols]")
    try:
        spec = make_spec(env, None if grid is None else (grid[0], grid[1]))
    except SpecError as err:
        raise ProtocolError(str(err)) from None

    practice = raw.get("practice", {})
    trials = raw.get("trials")
    if not isinstance(practice, dict):
        raise ProtocolError("[practice] must be a table with levels")
    if not isinstance(trials, dict) or "levels" not in trials:
        raise ProtocolError("[trials] with levels is required")
    for name, table in (("practice", practice), ("trials", trials)):
        extra = set(table) - {"levels", "randomise"}
        if extra:
            raise ProtocolError(f"[{name}]: unknown keys {', '.join(sorted(extra))}")
    practice_levels = _levels(practice.get("levels", []), "practice.levels", test=False)
    trial_levels = _levels(trials["levels"], "trials.levels", test=True)
    if not trial_levels:
        raise ProtocolError("trials.levels must list at least one level")

    n_examples = raw.get("n_examples", 3)
    if not isinstance(n_examples, int) or isinstance(n_examples, bool) or not 0 <= n_examples <= 12:
        raise ProtocolError("n_examples must be an integer between 0 and 12")
    if "example_levels" in raw:
        example_levels = _levels(raw["example_levels"], "example_levels", test=False)
        if len(example_levels) < n_examples:
            raise ProtocolError(f"example_levels lists {len(example_levels)} levels but n_examples is {n_examples}")
        example_levels = example_levels[:n_examples]
    else:
        example_levels = [DEFAULT_EXAMPLE_START + k for k in range(n_examples)]
    if set(example_levels) & set(practice_levels):
        raise ProtocolError("example scenes and practice levels must differ, or practice would be seen twice")

    redirect_url = _str(raw, "redirect_url", limit=2000)
    if redirect_url and not re.match(r"^https?://", redirect_url):
        raise ProtocolError("redirect_url must start with http:// or https://")
    code = _str(raw, "completion_code", limit=64)
    if code is not None and not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", code):
        raise ProtocolError("completion_code must be 1-64 letters, digits, '_' or '-'")

    questions_raw = raw.get("questionnaire", [])
    if not isinstance(questions_raw, list):
        raise ProtocolError("questionnaire must be an array of tables ([[questionnaire]])")
    questions = [_question(q, i) for i, q in enumerate(questions_raw)]
    if len({q.id for q in questions}) != len(questions):
        raise ProtocolError("questionnaire ids must be unique")

    return Protocol(
        slug=slug,
        title=_str(raw, "title", slug, limit=200) or slug,
        env=spec.name,
        grid=spec.grid,
        practice_levels=practice_levels,
        trial_levels=trial_levels,
        example_levels=example_levels,
        randomise_practice=_bool(practice, "randomise", False),
        randomise_trials=_bool(trials, "randomise", True),
        visited_aid=_bool(raw, "visited_aid", False),
        completion_code=code,
        redirect_url=redirect_url or None,
        consent_html=_str(raw, "consent_html", "") or "",
        instructions_html=_str(raw, "instructions_html", "") or "",
        questionnaire=questions,
    )


def load_protocol(path: str | Path) -> tuple[Protocol, str]:
    """Read and validate a protocol file; returns the protocol and its text."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ProtocolError(f"cannot read protocol {path}: {err}") from None
    return parse_protocol(text), text


def bundled_protocol(name: str) -> tuple[Protocol, str]:
    """A protocol shipped in studies/protocols/ by file stem (e.g. "demo")."""
    from . import PROTOCOLS_DIR

    return load_protocol(PROTOCOLS_DIR / f"{name}.toml")
