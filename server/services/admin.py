"""The admin service: participants' review (status, reset, deletion), study state, and humans against
agents on a study's levels. The JSON admin API and the admin pages both call these."""

from __future__ import annotations

from sqlalchemy import select

from server.core import models
from server.core.errors import Conflict, Invalid, NotFound
from server.schemas import AdminEpisode, EvaluationAccepted, ParticipantAdmin, StudyAdmin
from server.services.places import time_out_idle
from server.services.players import check_agent
from server.services.sessions import current_episode
from server.services.studies import study_admin
from server.services.study_store import (
    delete_participant_data,
    finished_trials,
    human_row,
    protocol_of,
    quality_flags,
    restored_status,
    set_status,
    study_by_slug,
)
from vsearch_core.envs.specs import make_spec
from vsearch_core.metrics import episode_success


def participant_admin(p: models.Participant, slug: str, flags: list[str]) -> ParticipantAdmin:
    return ParticipantAdmin(
        participant_id=p.id, pid=p.pid, claimed_pid=p.claimed_pid, study=slug, phase=p.phase,
        practice_index=p.practice_index, trial_index=p.trial_index, created_at=p.created_at,
        completed_at=p.completed_at, completion_code=p.completion_code, status=p.status,
        status_reason=p.status_reason, condition=p.condition, flags=flags)


def list_participants(session, study: str | None = None, db=None) -> list[ParticipantAdmin]:
    """Every participant (of one study), with status, condition and automatic quality flags to review.

    With `db`, participants idle past their study's place timeout are marked timed_out first."""
    if db is not None:
        for s in ([study_by_slug(session, study)] if study is not None else session.scalars(select(models.Study))):
            time_out_idle(db, session, s)
    q = select(models.Participant, models.Study).join(models.Study, models.Study.id == models.Participant.study_id)
    if study is not None:
        q = q.where(models.Participant.study_id == study_by_slug(session, study).id)
    flags: dict[int, dict[str, list[str]]] = {}
    out = []
    for p, s in session.execute(q.order_by(models.Participant.created_at)):
        if s.id not in flags:
            flags[s.id] = quality_flags(session, s)
        out.append(participant_admin(p, s.slug, flags[s.id].get(p.id, [])))
    return out


def get_participant(session, participant_id: str) -> models.Participant:
    participant = session.get(models.Participant, participant_id)
    if participant is None:
        raise NotFound("no such participant")
    return participant


def change_status(db, session, participant_id: str, status: str, reason: str | None) -> ParticipantAdmin:
    """Exclude a participant from the human rows (with a reason), or restore them."""
    p = get_participant(session, participant_id)
    study = session.get(models.Study, p.study_id)
    if p.status in (models.Status.WITHDRAWN, models.Status.DECLINED):
        raise Conflict(f"the participant has {p.status}; their status cannot change")
    if p.status == models.Status.TIMED_OUT:
        raise Conflict("the participant timed out and gave its place back; their status cannot change "
                       "(Reset sends them back to consent)")
    if status == models.Status.EXCLUDED:
        if not (reason or "").strip():
            raise Invalid("say why the participant is excluded (reason)")
        set_status(db, session, p, models.Status.EXCLUDED, reason.strip())
    elif p.status == models.Status.EXCLUDED:
        set_status(db, session, p, restored_status(study, p), None)
    return participant_admin(p, study.slug, quality_flags(session, study).get(p.id, []))


def reset_participant(db, session, participant_id: str) -> ParticipantAdmin:
    """Delete a participant's data and send them back to consent (a test run, or a broken session)."""
    p = get_participant(session, participant_id)
    study = session.get(models.Study, p.study_id)
    delete_participant_data(db, session, p)
    with db.transaction(session):
        p.phase, p.practice_index, p.trial_index, p.comprehension_attempts = models.Phase.CONSENT, 0, 0, 0
        p.consent_at = p.instructions_at = p.trials_done_at = p.completed_at = None
        p.declined_at = p.withdrawn_at = p.timed_out_at = None
        p.trial_levels, p.condition, p.seen_at = None, None, models.utcnow()  # assigned again at consent
        p.completion_code, p.status_reason = None, None
        p.status = models.Status.PREVIEW if restored_status(study, p) == models.Status.PREVIEW else models.Status.ACTIVE
    return participant_admin(p, study.slug, [])


def withdraw_participant(db, session, participant_id: str) -> dict:
    """Delete a participant's data on their request; the row stays, marked withdrawn, so counts stay right."""
    p = get_participant(session, participant_id)
    deleted = delete_participant_data(db, session, p)
    if p.status != models.Status.WITHDRAWN:
        with db.transaction(session):
            p.status, p.withdrawn_at = models.Status.WITHDRAWN, p.withdrawn_at or models.utcnow()
    return {"participant_id": p.id, "deleted": deleted}


def open_episode(session, participant_id: str) -> AdminEpisode:
    """The participant's current episode with its level and target cells."""
    participant = get_participant(session, participant_id)
    e = current_episode(session, participant)
    if e is None:
        raise NotFound(f"the participant has no open episode (phase {participant.phase!r})")
    return AdminEpisode(episode_id=e.id, participant_id=participant.id, kind=e.kind, index=e.index, level=e.level,
                        position=[e.row, e.col], step=e.step, found=e.found, done=e.done, target_cells=e.target_cells)


def set_study_state(db, session, slug: str, state: str) -> StudyAdmin:
    """Open a study to new participants, or close it (those already in it can finish)."""
    study = study_by_slug(session, slug)
    with db.transaction(session):
        study.state = state
    return study_admin(session, study)


def set_study_published(db, session, slug: str, published: bool) -> StudyAdmin:
    """Publish the study's trial levels (once the study is over), or make them private again."""
    study = study_by_slug(session, slug)
    with db.transaction(session):
        study.published = published
    return study_admin(session, study)


def queue_study_evaluation(db, session, jobs, settings, slug: str, agent: str, runs: int, *, seed: int = 0,
                           deterministic: bool = False) -> EvaluationAccepted:
    """Evaluate an agent on the study's own trial levels, to compare it with the study's participants."""
    study = study_by_slug(session, slug)
    protocol = protocol_of(study)
    spec = make_spec(protocol.env, protocol.grid)
    check_agent(session, settings.resolved_data_dir(), agent, spec)
    n = len(protocol.trial_levels)
    job = models.Evaluation(
        id=models.new_id(), env=spec.name, grid_h=spec.grid[0], grid_w=spec.grid[1], agent=agent,
        episodes=n, runs=runs, seed=seed, deterministic=deterministic, status="queued", done=0,
        total=n * runs, created_at=models.utcnow(), client="admin", study_id=study.id)
    with db.transaction(session):
        session.add(job)
    jobs.submit(job.id)
    return EvaluationAccepted(id=job.id, status=job.status)


def _compared_evaluations(evaluations: list[models.Evaluation]) -> dict[str, models.Evaluation]:
    """One evaluation per agent for the per-level columns: its newest finished one (else its newest)."""
    chosen: dict[str, models.Evaluation] = {}
    for e in evaluations:  # oldest first
        old = chosen.get(e.agent)
        if old is None or e.status == "done" or old.status != "done":
            chosen[e.agent] = e
    return chosen


def study_comparison(session, slug: str) -> dict:
    """Humans and agents on the study's levels: the human row, each agent evaluation's metrics, and per level
    the counted participants' and each agent's replays (for /replays/compare).

    The per-level humans are exactly the human row's (complete, not excluded, of a study that counts);
    the per-level agents are one column per agent, from that agent's newest finished evaluation. Levels
    are strings: 64-bit ids that JavaScript numbers would round.
    """
    study = study_by_slug(session, slug)
    protocol = protocol_of(study)
    evaluations = list(session.scalars(select(models.Evaluation).where(models.Evaluation.study_id == study.id)
                                       .order_by(models.Evaluation.created_at)))
    columns = _compared_evaluations(evaluations)
    counted = {t.participant for t in finished_trials(session, study)}  # the human row's participants
    levels = []
    for i, level in enumerate(protocol.trial_levels):
        humans = session.execute(
            select(models.Episode.replay_id, models.Episode.participant_id, models.Episode.step,
                   models.Episode.found, models.Episode.num_targets)
            .join(models.Participant, models.Participant.id == models.Episode.participant_id)
            .where(models.Participant.study_id == study.id, models.Episode.kind == models.EpisodeKind.TRIAL,
                   models.Episode.level == level, models.Episode.replay_id.is_not(None))
            .order_by(models.Episode.created_at)).all()
        agents = session.execute(
            select(models.Replay.id, models.Replay.agent, models.Replay.steps, models.Replay.success,
                   models.Replay.evaluation_id)
            .where(models.Replay.level == level,
                   models.Replay.evaluation_id.in_([e.id for e in columns.values()]))
            .order_by(models.Replay.run)).all() if columns else []
        by_agent: dict[str, list[dict]] = {agent: [] for agent in columns}
        for r, a, s, ok, ev in agents:
            by_agent[a].append({"replay_id": r, "agent": a, "steps": s, "success": bool(ok), "evaluation_id": ev})
        levels.append({
            "trial": i, "level": str(level),
            "humans": [{"replay_id": r, "participant_id": p, "steps": s, "success": episode_success(f, n)}
                       for r, p, s, f, n in humans if p in counted],
            "agents": by_agent,
        })
    return {
        "study": study.slug, "env": protocol.env, "human": human_row(session, study),
        "step_limit": protocol.step_limit, "time_limit_s": protocol.time_limit_s,
        "env_max_steps": make_spec(protocol.env, protocol.grid).max_steps,
        "evaluations": [{"id": e.id, "agent": e.agent, "status": e.status, "runs": e.runs, "metrics": e.metrics,
                         "max_steps": (e.metrics or {}).get("max_steps"),
                         "progress": {"done": e.done, "total": e.total}} for e in evaluations],
        "columns": [{"agent": a, "evaluation_id": e.id, "status": e.status} for a, e in columns.items()],
        "levels": levels,
    }
