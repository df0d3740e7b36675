"""A study as the participant sees it (no levels, no answers) and as the admin sees it (with counts)."""

from __future__ import annotations

from sqlalchemy import select

from server.core import models
from server.schemas import StudyAdmin, StudyPublic
from server.services.study_store import join_refusal, place_counts, protocol_of, study_counts


def study_public(study: models.Study, session=None) -> StudyPublic:
    p = protocol_of(study)
    return StudyPublic(
        slug=p.slug, title=p.title, env=p.env, grid=list(p.grid), consent_html=p.consent_html,
        instructions_html=p.instructions_html, n_examples=p.n_examples, n_practice=len(p.practice_levels),
        n_trials=p.n_trials, visited_aid=p.visited_aid,
        questionnaire=[{"id": q.id, "text": q.text, "kind": q.kind, "options": q.options, "required": q.required}
                       for q in p.questionnaire],
        comprehension=[{"id": c.id, "text": c.text, "options": c.options} for c in p.comprehension],
        step_limit=p.step_limit, time_limit_s=p.time_limit_s, screen_out_code=p.screen_out_code,
        fullscreen=p.fullscreen, reveal=p.reveal, place_timeout_min=p.place_timeout_min, client=p.client,
        open=session is None or join_refusal(session, study) is None,
        withdraw=p.withdraw,
    )


def all_studies(session) -> list[StudyAdmin]:
    return [study_admin(session, s) for s in session.scalars(select(models.Study).order_by(models.Study.created_at))]


def study_admin(session, study: models.Study) -> StudyAdmin:
    return StudyAdmin(**study_public(study, session).model_dump(), created_at=study.created_at,
                      state=study.state, preview=protocol_of(study).preview, published=study.published,
                      pool=protocol_of(study).pool, **study_counts(session, study), **place_counts(session, study))
