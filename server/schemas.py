"""Request (XCreate) and response (XPublic) shapes, kept apart from the table models.

Response models are the only way data leaves the server, so a field that is not
declared here cannot leak: target cells appear only on shapes of finished episodes,
and no participant-facing shape has a level.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PlainSerializer, WithJsonSchema

from server.core.models import EpisodeKind, Phase
from vsearch_core.envs.specs import NUM_TEST_LEVELS, NUM_TEST_RUNS

MAX_LEVEL = 2**63 - 1
ActionName = Literal["UP", "DOWN", "LEFT", "RIGHT", "INDICATE"]
Cell = Annotated[list[int], Field(min_length=2, max_length=2)]
GridIn = Annotated[int, Field(ge=2, le=32)] | Annotated[list[Annotated[int, Field(ge=2, le=32)]], Field(min_length=2, max_length=2)]
Name = Annotated[str, Field(min_length=1, max_length=128)]
ClientTs = Annotated[float, Field(allow_inf_nan=False)]
# A level id in a response: a JSON string of digits, since 64-bit ids (every study level is >= 2**62)
# do not survive a JavaScript number. Python reads it back with int().
LevelId = Annotated[int, PlainSerializer(str, return_type=str, when_used="json"),
                    WithJsonSchema({"type": "string", "pattern": "^[0-9]{1,19}$",
                                    "description": "a level id as a string of digits (64-bit)"}, mode="serialization")]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Health(BaseModel):
    status: str
    version: str


class EnvPublic(BaseModel):
    name: str
    grid: Cell
    wrap_cols: bool
    max_steps: int
    num_targets: int
    gym_id: str
    agents: list[str]


# ---- episodes -----------------------------------------------------------------------
class PlayOptions(Strict):
    """What an agent plays on: the env and grid, and how the agent draws its actions."""

    env: Annotated[str, Field(max_length=32)]
    grid: GridIn | None = None
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = 0
    """Random seed of the agent's policy (run r of an evaluation uses seed + r)."""
    deterministic: bool = False
    """Trained agents take their most likely action instead of sampling."""


class EpisodeCreate(PlayOptions):
    level: Annotated[int, Field(ge=0, le=MAX_LEVEL)]
    agent: Name | None = None
    """A baseline, shipped policy or uploaded checkpoint id that plays the whole episode now."""


class EpisodeMetrics(BaseModel):
    """One finished episode's score (the same fields as vsearch_core.replay.Replay.metrics())."""

    steps: int
    success: bool
    shortest: int
    spl: float
    found: int


class EpisodePublic(BaseModel):
    id: str
    env: str
    grid: Cell
    level: int
    agent: str | None = None
    position: Cell
    step: int
    found: int
    targets: int
    done: bool
    terminated: bool
    truncated: bool
    target_cells: list[Cell] | None = None
    replay_id: str | None = None
    metrics: EpisodeMetrics | None = None


class AgentPlay(BaseModel):
    """An agent episode still playing when `POST /api/episodes` answered (202): poll `url`."""

    id: str
    status: Literal["playing", "done", "failed"]
    env: str
    agent: str
    level: int
    url: str
    episode: EpisodePublic | None = None
    """The finished episode, once `status` is done."""
    error: str | None = None
    """Why the play failed (the agent processes were busy or stopped, the server restarted...)."""


class StepCreate(Strict):
    seq: Annotated[int, Field(ge=1, le=100_000)]
    """1 for the first step; must be the steps so far plus one (or the last seq again, to retry)."""
    action: ActionName
    client_ts: ClientTs | None = None
    """The client's clock at the key press (any unit; stored as given)."""


class StepPublic(BaseModel):
    seq: int
    position: Cell
    reward: float
    found: int
    step: int
    terminated: bool
    truncated: bool


class StepRecord(BaseModel):
    seq: int
    action: ActionName
    position: Cell
    found: int
    server_ts: datetime
    client_ts: float | None


# ---- policies and evaluations ------------------------------------------------------
class PolicyPublic(BaseModel):
    name: str
    """What to pass as `agent`: a baseline or shipped name, or an uploaded checkpoint's id."""
    kind: Literal["baseline", "shipped", "uploaded"]
    envs: list[str]
    available: bool
    detail: str | None = None
    id: str | None = None
    size: int | None = None
    created_at: datetime | None = None


class PolicyUploaded(BaseModel):
    id: str
    name: str
    size: int
    sha256: str


class EvaluationCreate(PlayOptions):
    agent: Name
    episodes: Annotated[int, Field(ge=1, le=NUM_TEST_LEVELS)] = NUM_TEST_LEVELS
    """The first N levels of the fixed held-out test set."""
    runs: Annotated[int, Field(ge=1, le=5)] = NUM_TEST_RUNS


class EvaluationAccepted(BaseModel):
    id: str
    status: str


class Progress(BaseModel):
    done: int
    total: int


class Stat(BaseModel):
    mean: float | None
    std: float | None


class MetricsSummary(BaseModel):
    """The same fields as `vsearch evaluate --json`."""

    env: str
    agent: str
    episodes: int
    runs: int
    spl: Stat
    success: Stat
    length: Stat
    behaviour: dict[str, dict[str, float | int | None]] | None = None
    """where the steps went (`vsearch evaluate --behaviour`, docs/RULES.md §4.4): over all episodes and
    over the successful ones past twice the median; null for jobs finished before it existed"""


class EvaluationPublic(BaseModel):
    id: str
    env: str
    grid: Cell
    agent: str
    episodes: int
    runs: int
    status: Literal["queued", "running", "done", "failed"]
    progress: Progress
    metrics: MetricsSummary | None
    error: str | None = None
    created_at: datetime
    finished_at: datetime | None = None


# ---- replays and results -------------------------------------------------------------
ReplayMetrics = EpisodeMetrics


class ReplayBehaviour(BaseModel):
    """Where an episode's steps went (vsearch_core.behaviour.EpisodeBehaviour, docs/RULES.md §4.4)."""

    steps: int
    moves: int
    blocked: int
    """moves off the grid's edge, which leave the player in place"""
    revisits: int
    """moves into a cell occupied earlier in the episode"""
    cells_visited: int
    presses: int
    wasted_presses: int
    """INDICATE presses that found no target"""
    target_cells: int
    passed_over: int
    """target cells left while still unfound"""


class ReplayPublic(BaseModel):
    id: str
    created_at: datetime
    format: str
    env: str
    grid: Cell
    level: LevelId
    player: str
    agent: str
    actions: list[int]
    positions: list[Cell]
    found_steps: list[int]
    target_cells: list[Cell]
    seed: int | None = None
    timestamps: list[float] | None = None
    version: str
    metrics: ReplayMetrics
    behaviour: ReplayBehaviour
    """computed from the path when the replay is read, so replays stored before it have it too"""
    has_memory: bool


class ReplaySummary(BaseModel):
    id: str
    env: str
    level: LevelId
    player: str
    agent: str
    steps: int
    success: bool
    spl: float
    has_memory: bool
    evaluation_id: str | None = None
    created_at: datetime


class ReplayRef(BaseModel):
    id: str
    url: str


class ResultRow(BaseModel):
    env: str
    agent: str
    kind: Literal["baseline", "agent", "human"]
    spl: Stat
    success: Stat
    length: Stat
    runs: int | None
    episodes: int | None
    source: str


class Results(BaseModel):
    rows: list[ResultRow]
    thesis: list[ResultRow]
    curves: list[str]


# ---- studies, participants, sessions ---------------------------------------------------
class StudyCreate(Strict):
    protocol: Annotated[str, Field(min_length=1, max_length=60_000)]
    """The protocol TOML text (see studies/protocol.py)."""


class QuestionPublic(BaseModel):
    id: str
    text: str
    kind: Literal["text", "likert", "choice"]
    options: list[str] | None = None
    required: bool = False


class ComprehensionPublic(BaseModel):
    id: str
    text: str
    options: list[str]


class StudyPublic(BaseModel):
    slug: str
    title: str
    env: str
    grid: Cell
    consent_html: str
    instructions_html: str
    n_examples: int
    n_practice: int
    n_trials: int
    visited_aid: bool
    """The protocol's own setting; with conditions, each participant's session says theirs."""
    questionnaire: list[QuestionPublic]
    comprehension: list[ComprehensionPublic] = []
    """Questions on the instructions (their answers stay on the server)."""
    step_limit: int | None = None
    time_limit_s: float | None = None
    open: bool = True
    """False when the study takes no new participants (closed by the admin, or full)."""
    screen_out_code: str | None = None
    """The code for a device that cannot take part (a phone, tablet or small window), if the study has one."""
    withdraw: Literal["delete", "mark"] = "delete"
    """What a withdrawal does to the participant's data: deletes them, or keeps them marked withdrawn."""
    fullscreen: bool = False
    """Whether the play page offers full screen before the searches."""
    reveal: Literal["trial", "end", "never"] = "never"
    """When a trial's targets are shown: after each trial, all at the end of the study, or never."""
    place_timeout_min: float = 60.0
    """A consented participant idle this long gives its place back (its session ends as timed_out)."""
    client: Literal["page", "viser", "either"] = "page"
    """Which front end plays it: the browser's play page, the 3D viewer (`vsearch view --play --study`), or either."""


class StudyAdmin(StudyPublic):
    created_at: datetime
    participants: int
    completed: int
    trials_done: int
    counting: int = 0
    """Complete participants whose data enter the human rows (none in a preview study)."""
    excluded: int = 0
    withdrawn: int = 0
    places_held: int = 0
    """Consented participants holding a place (a join holds none until consent)."""
    places_free: int | None = None
    """Places left toward max_participants (None: the study has no maximum)."""
    timed_out: int = 0
    """Participants who gave their place back by idling past place_timeout_min."""
    not_consented: int = 0
    """Joins that have not consented (yet): they hold nothing."""
    pool: int = 0
    """The study's trial levels (each participant plays n_trials of them)."""
    state: str = "open"
    preview: bool = False
    published: bool = False


# never starting with @ or - (nor = + tab CR, which it excludes anyway): exported, a spreadsheet would
# run such an id as a formula. webui/static/common.js PID_PATTERN is the same rule.
PanelId = Annotated[str, Field(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:][A-Za-z0-9_.@:-]*$")]


class ParticipantCreate(Strict):
    pid: PanelId
    """The recruitment panel's participant id, taken from the play URL."""
    token: Annotated[str, Field(min_length=1, max_length=128)] | None = None
    """The participant token from an earlier join: proof that resumes that participant."""
    panel_session: PanelId | None = None
    """The panel's session id (Prolific SESSION_ID, MTurk assignmentId) from the play URL. Stored at the
    first join; sent again, it resumes that participant."""
    panel_study: PanelId | None = None
    """Prolific's STUDY_ID from the play URL (stored for the export)."""
    assignment_id: PanelId | None = None
    """MTurk's assignmentId (stored for the export)."""
    hit_id: PanelId | None = None
    """MTurk's hitId (stored for the export)."""


class ParticipantJoined(BaseModel):
    participant_id: str
    token: str
    resumed: bool


class SessionEpisode(BaseModel):
    """A participant's episode: no level, and target cells only once it is done."""

    episode_id: str
    kind: Literal[EpisodeKind.PRACTICE, EpisodeKind.TRIAL]
    index: int
    grid: Cell
    position: Cell
    step: int
    found: int
    targets: int
    done: bool
    terminated: bool
    truncated: bool
    success: bool | None = None
    """Once done: whether every target was found (the server's one definition; pages do not recompute it)."""
    visited: list[Cell] | None = None
    target_cells: list[Cell] | None = None
    step_limit: int | None = None
    """The trial ends after this many steps (a study's limit)."""
    time_left_s: float | None = None
    """Seconds until the trial ends by the study's time limit (counted from when it was first shown)."""
    path: list[Cell] | None = None
    """The participant's own positions from the start, in order, so a reload keeps the path drawn at the end."""


class RevealedTrial(BaseModel):
    """A finished trial as shown at the end of a study with `reveal = "end"` (its scene:
    GET /api/session/trials/{index}/scene.png)."""

    index: int
    steps: int
    found: int
    targets: int
    success: bool
    target_cells: list[Cell]


class SessionState(BaseModel):
    phase: Phase
    practice_index: int
    n_practice: int
    trial_index: int
    n_trials: int
    episode: SessionEpisode | None = None
    completion_code: str | None = None
    redirect_url: str | None = None
    replays: list[str] | None = None
    """Replay ids of this participant's finished episodes (once complete; trial replays only where the
    study's levels are published)."""
    revealed: list[RevealedTrial] | None = None
    """Once complete, in a study with `reveal = "end"`: each finished trial with its targets."""
    visited_aid: bool = False
    """Whether this participant sees the visited-cells aid (their condition's setting)."""
    comprehension_failed: bool = False
    """True right after a comprehension check with a wrong answer: read the instructions again."""
    comprehension_wrong: list[str] = []
    """Right after a failed check: the ids of the items answered wrongly (the others were right)."""
    comprehension_attempts: int = 0


class ComprehensionCreate(Strict):
    answers: dict[Annotated[str, Field(max_length=64)], Annotated[str, Field(max_length=2000)]]


class ParticipantStatusUpdate(Strict):
    status: Literal["excluded", "restored"]
    """`excluded` takes the participant out of the human rows; `restored` undoes an exclusion."""
    reason: Annotated[str, Field(max_length=2000)] | None = None


class SessionStepPublic(BaseModel):
    seq: int
    position: Cell
    found: int
    step: int
    terminated: bool
    truncated: bool
    done: bool
    success: bool | None = None
    """Once done: whether every target was found."""
    target_cells: list[Cell] | None = None
    view: str | None = None
    """The view at `position` as a data:image/png;base64 URL, so that a key press costs one round trip.
    Only the cell just entered is ever sent: no view of a cell the participant has not paid a step for."""


class EventIn(Strict):
    type: Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_.:-]+$")]
    client_ts: ClientTs | None = None
    detail: Any = None


class EventsCreate(Strict):
    events: Annotated[list[EventIn], Field(max_length=500)]


class EventsStored(BaseModel):
    stored: int


AnswerValue = Annotated[str, Field(max_length=5000)] | int | bool | None


class QuestionnaireCreate(Strict):
    answers: Annotated[dict[Annotated[str, Field(max_length=64)], AnswerValue], Field(max_length=100)]


class AdminEpisode(BaseModel):
    """Monitoring and test-oracle view of a participant's current episode, targets included."""

    episode_id: str
    participant_id: str
    kind: str
    index: int
    level: LevelId
    position: Cell
    step: int
    found: int
    done: bool
    target_cells: list[Cell]


SessionStepCreate = StepCreate


class ParticipantAdmin(BaseModel):
    participant_id: str
    pid: str
    claimed_pid: str | None = None
    """Set when this participant joined under a pid that was already taken, without proof of being its
    owner: they got a participant of their own (pid `<claimed pid>#<suffix>`)."""
    study: str
    phase: str
    practice_index: int
    trial_index: int
    created_at: datetime
    completed_at: datetime | None
    completion_code: str | None
    status: str = "active"
    status_reason: str | None = None
    condition: str | None = None
    flags: list[str] = []


class StudyState(BaseModel):
    state: Literal["open", "closed"]


class StudyPublish(BaseModel):
    published: bool
    """True serves the study's trial levels publicly: scenes, replays, agent comparisons."""


class StudyEvaluationCreate(BaseModel):
    agent: Annotated[str, Field(min_length=1, max_length=128)]
    runs: Annotated[int, Field(ge=1, le=5)] = NUM_TEST_RUNS
    deterministic: bool = False
    seed: Annotated[int, Field(ge=0, le=2**31)] = 0
