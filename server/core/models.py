"""SQLAlchemy 2.0 table models. Secret columns (target cells, levels of study episodes) stay here.

Request and response shapes live in `schemas.py`; nothing here is returned as is.
"""

from __future__ import annotations

import secrets
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import JSON, BigInteger, Float, ForeignKey, Index, LargeBinary, String, Text, UniqueConstraint, false
from sqlalchemy.orm import DeclarativeBase, Mapped, deferred, mapped_column

from vsearch_core.metrics import episode_success


class Base(DeclarativeBase):
    pass


class Status(StrEnum):
    """A participant's standing; only COMPLETE ones of a study that counts enter the human rows."""

    ACTIVE = "active"
    COMPLETE = "complete"
    EXCLUDED = "excluded"
    WITHDRAWN = "withdrawn"
    DECLINED = "declined"
    PREVIEW = "preview"
    TIMED_OUT = "timed_out"  # idle past the protocol's place_timeout_min after consent: the place went back


class Phase(StrEnum):
    """Where a participant is in the study flow, in order (the last two end it early)."""

    CONSENT = "consent"
    INSTRUCTIONS = "instructions"
    COMPREHENSION = "comprehension"
    PRACTICE = "practice"
    TRIALS = "trials"
    QUESTIONNAIRE = "questionnaire"
    COMPLETE = "complete"
    DECLINED = "declined"
    WITHDRAWN = "withdrawn"
    TIMED_OUT = "timed_out"


class EpisodeKind(StrEnum):
    API = "api"
    AGENT = "agent"
    PRACTICE = "practice"
    TRIAL = "trial"


def new_id() -> str:
    """An opaque, unguessable id (96 random bits, URL-safe)."""
    return secrets.token_urlsafe(12)


def utcnow() -> datetime:
    return datetime.now(UTC)


class ServerConfig(Base):
    """Small key/value facts the server keeps across restarts (the generated admin token)."""

    __tablename__ = "server_config"
    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    value: Mapped[str] = mapped_column(Text)


class RateBucket(Base):
    """One client's token bucket of a quota that every worker process shares (server/core/quotas.py)."""

    __tablename__ = "rate_buckets"
    key: Mapped[str] = mapped_column(String(160), primary_key=True)  # "<quota>:<client address>"
    tokens: Mapped[float] = mapped_column(Float)
    stamp: Mapped[float] = mapped_column(Float, index=True)  # unix time of its last update


class AdminSession(Base):
    """An /admin login: the SHA-256 of its random session id (the cookie holds the id itself) and
    its times, in seconds since the epoch; it ends when idle or old for too long, or at logout."""

    __tablename__ = "admin_sessions"
    __table_args__ = (Index("ix_admin_sessions_seen", "seen"),)
    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    created: Mapped[float] = mapped_column(Float)  # double precision on both backends
    seen: Mapped[float] = mapped_column(Float)
    client: Mapped[str | None] = mapped_column(String(64))


class Study(Base):
    __tablename__ = "studies"
    id: Mapped[int] = mapped_column(primary_key=True)
    slug: Mapped[str] = mapped_column(String(64), unique=True)
    title: Mapped[str] = mapped_column(String(200))
    protocol_toml: Mapped[str] = mapped_column(Text)
    protocol: Mapped[dict[str, Any]] = mapped_column(JSON)  # the validated protocol as plain data (private levels too)
    state: Mapped[str] = mapped_column(String(16), default="open", server_default="open")  # open | closed
    # whether its trial levels' scenes, replays and agent comparisons may be served publicly
    published: Mapped[bool] = mapped_column(default=False, server_default=false())
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Participant(Base):
    """One person in one study, with their place in the flow (the session state)."""

    __tablename__ = "participants"
    __table_args__ = (UniqueConstraint("study_id", "pid"),
                      # places are counted over the consented, and a pid's earlier joins looked up by claim
                      Index("ix_participants_study_consent", "study_id", "consent_at"),
                      Index("ix_participants_study_claimed", "study_id", "claimed_pid"))
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id"))
    pid: Mapped[str] = mapped_column(String(128))  # the recruitment panel's id, from the URL
    token: Mapped[str] = mapped_column(String(64), unique=True)
    # SHA-256 of the panel's session id at first join (Prolific SESSION_ID, else MTurk's assignmentId): it
    # proves a return visit, so SESSION_ID is kept nowhere in plain (migration 0006 dropped that column)
    panel_session: Mapped[str | None] = mapped_column(String(64))
    claimed_pid: Mapped[str | None] = mapped_column(String(128))  # set when someone joined under a taken pid
    events: Mapped[int] = mapped_column(default=0, server_default="0")  # browser events stored so far
    order_seed: Mapped[int] = mapped_column(BigInteger)  # fixes this person's practice and trial order
    phase: Mapped[str] = mapped_column(String(16), default=Phase.CONSENT.value)
    practice_index: Mapped[int] = mapped_column(default=0)
    trial_index: Mapped[int] = mapped_column(default=0)
    # the participant's trial levels from the study's pool, assigned at consent (NULL: the whole pool,
    # for a study whose participants all play every level, or not assigned yet)
    trial_levels: Mapped[list[int] | None] = mapped_column(JSON)
    completion_code: Mapped[str | None] = mapped_column(String(64))
    answers: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    # active | complete | excluded | withdrawn | declined | preview; only complete ones of counting studies count
    status: Mapped[str] = mapped_column(String(16), default=Status.ACTIVE.value, server_default=Status.ACTIVE.value)
    status_reason: Mapped[str | None] = mapped_column(Text)  # why the admin excluded them
    condition: Mapped[str | None] = mapped_column(String(64))  # the between-subject condition, if any
    panel_study: Mapped[str | None] = mapped_column(String(128))  # Prolific STUDY_ID
    panel_assignment: Mapped[str | None] = mapped_column(String(128))  # MTurk assignmentId
    panel_hit: Mapped[str | None] = mapped_column(String(128))  # MTurk hitId
    comprehension_attempts: Mapped[int] = mapped_column(default=0, server_default="0")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    consent_at: Mapped[datetime | None]
    instructions_at: Mapped[datetime | None]
    trials_done_at: Mapped[datetime | None]
    completed_at: Mapped[datetime | None]
    declined_at: Mapped[datetime | None]
    withdrawn_at: Mapped[datetime | None]
    seen_at: Mapped[datetime | None]  # the last request with the token (to the minute): idle time counts from it
    timed_out_at: Mapped[datetime | None]


class Episode(Base):
    """One search episode: played through the API, by an agent, or by a participant."""

    __tablename__ = "episodes"
    # one episode per (participant, practice/trial, index); API episodes have NULLs there and never clash
    __table_args__ = (UniqueConstraint("participant_id", "kind", "index", name="uq_episodes_participant_slot"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    env: Mapped[str] = mapped_column(String(32))
    grid_h: Mapped[int]
    grid_w: Mapped[int]
    level: Mapped[int] = mapped_column(BigInteger)
    kind: Mapped[str] = mapped_column(String(16))  # api | agent | practice | trial
    agent: Mapped[str | None] = mapped_column(String(128))
    participant_id: Mapped[str | None] = mapped_column(ForeignKey("participants.id"))
    index: Mapped[int | None]  # position in the participant's practice or trial list
    start_row: Mapped[int]
    start_col: Mapped[int]
    row: Mapped[int]
    col: Mapped[int]
    step: Mapped[int] = mapped_column(default=0)
    found: Mapped[int] = mapped_column(default=0)
    num_targets: Mapped[int]
    target_cells: Mapped[list[list[int]]] = mapped_column(JSON)  # secret until done
    shortest: Mapped[int]
    terminated: Mapped[bool] = mapped_column(default=False)
    truncated: Mapped[bool] = mapped_column(default=False)
    replay_id: Mapped[str | None] = mapped_column(String(32))
    max_steps: Mapped[int | None]  # a study's per-trial step limit (the env's own limit otherwise)
    # a participant's episode: the front ends that opened it, "page", "viser" or "page,viser" (a resume in the other)
    client: Mapped[str | None] = mapped_column(String(32))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None]

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated

    @property
    def success(self) -> bool:
        return episode_success(self.found, self.num_targets)

    @property
    def grid(self) -> tuple[int, int]:
        return (self.grid_h, self.grid_w)


class Step(Base):
    """One committed action; (episode_id, seq) is unique, which makes retries idempotent."""

    __tablename__ = "steps"
    __table_args__ = (UniqueConstraint("episode_id", "seq", name="uq_steps_episode_seq"),)
    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    episode_id: Mapped[str] = mapped_column(ForeignKey("episodes.id"))
    seq: Mapped[int]
    action: Mapped[int]
    row: Mapped[int]
    col: Mapped[int]
    reward: Mapped[float]
    found_now: Mapped[int]
    found: Mapped[int]
    terminated: Mapped[bool]
    truncated: Mapped[bool]
    server_ts: Mapped[datetime] = mapped_column(default=utcnow)
    client_ts: Mapped[float | None]


class Event(Base):
    """A browser event of a participant (focus, blur, keydown, visibility, ...)."""

    __tablename__ = "events"
    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    participant_id: Mapped[str] = mapped_column(ForeignKey("participants.id"), index=True)
    episode_id: Mapped[str | None] = mapped_column(String(32))
    type: Mapped[str] = mapped_column(String(32))
    client_ts: Mapped[float | None]
    server_ts: Mapped[datetime] = mapped_column(default=utcnow)
    detail: Mapped[Any | None] = mapped_column(JSON)


class Play(Base):
    """An agent episode asked for over the API that was still playing when its request was answered
    (202): the client polls it by id until `status` is done (with `episode_id`) or failed."""

    __tablename__ = "plays"
    __table_args__ = (Index("ix_plays_status", "status"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    status: Mapped[str] = mapped_column(String(16))  # playing | done | failed
    env: Mapped[str] = mapped_column(String(32))
    agent: Mapped[str] = mapped_column(String(128))
    level: Mapped[int] = mapped_column(BigInteger)
    episode_id: Mapped[str | None] = mapped_column(String(32))
    error: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    finished_at: Mapped[datetime | None]


class Evaluation(Base):
    """A persisted evaluation job: policy × env × test levels × runs."""

    __tablename__ = "evaluations"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    env: Mapped[str] = mapped_column(String(32))
    grid_h: Mapped[int]
    grid_w: Mapped[int]
    agent: Mapped[str] = mapped_column(String(128))
    episodes: Mapped[int]
    runs: Mapped[int]
    seed: Mapped[int] = mapped_column(BigInteger, default=0)
    deterministic: Mapped[bool] = mapped_column(default=False)
    status: Mapped[str] = mapped_column(String(16), default="queued")  # queued | running | done | failed
    done: Mapped[int] = mapped_column(default=0)
    total: Mapped[int]
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    error: Mapped[str | None] = mapped_column(Text)
    attempts: Mapped[int] = mapped_column(default=0)
    client: Mapped[str | None] = mapped_column(String(64), index=True)  # who queued it ("admin" or an address)
    study_id: Mapped[int | None]  # on a study's private trial levels (no FK: see migration 0003)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]


class Replay(Base):
    """A recorded finished episode (vsearch_core.replay.Replay as JSON, memory maps as a blob)."""

    __tablename__ = "replays"
    __table_args__ = (Index("ix_replays_lookup", "env", "level", "player"),)
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    env: Mapped[str] = mapped_column(String(32))
    grid_h: Mapped[int]
    grid_w: Mapped[int]
    level: Mapped[int] = mapped_column(BigInteger)
    player: Mapped[str] = mapped_column(String(16))  # agent | human
    agent: Mapped[str] = mapped_column(String(128))
    steps: Mapped[int]
    success: Mapped[bool]
    spl: Mapped[float]
    data: Mapped[dict[str, Any]] = mapped_column(JSON)
    memory: Mapped[bytes | None] = deferred(mapped_column(LargeBinary))
    has_memory: Mapped[bool] = mapped_column(default=False)
    episode_id: Mapped[str | None] = mapped_column(String(32))
    evaluation_id: Mapped[str | None] = mapped_column(ForeignKey("evaluations.id"), index=True)
    run: Mapped[int | None]
    created_at: Mapped[datetime] = mapped_column(default=utcnow)


class Policy(Base):
    """An uploaded checkpoint; the file lives under the data dir as `<id>.pt`."""

    __tablename__ = "policies"
    id: Mapped[str] = mapped_column(String(32), primary_key=True, default=new_id)
    name: Mapped[str] = mapped_column(String(128))
    kind: Mapped[str | None] = mapped_column(String(16))  # temporal | spatial, from the checkpoint
    env: Mapped[str | None] = mapped_column(String(32))
    grid_h: Mapped[int | None]
    grid_w: Mapped[int | None]
    size: Mapped[int]
    sha256: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
