"""Schemathesis over /openapi.json: generated requests to every operation never get a 5xx."""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from schemathesis import GenerationMode
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from server.main import create_app
from server.settings import Settings

_DIR = Path(tempfile.mkdtemp(prefix="vsearch-schema-"))
app = create_app(Settings(database_url=f"sqlite:///{_DIR / 'schema.db'}", admin_token="schema-admin",
                          runs_dir=_DIR / "runs"))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)
schema.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])  # valid and invalid input


def _participant_token() -> str:
    """A participant of the demo study already in its trials, so the session endpoints get past the token check."""
    from server import models

    with app.state.db.session() as s:
        study = s.query(models.Study).filter_by(slug="demo").one()
        s.add(models.Participant(study_id=study.id, pid="schema", token="schema-participant", order_seed=7,
                                 phase="trials"))
        s.commit()
    return "schema-participant"


HEADERS = {"Authorization": "Bearer schema-admin", "X-Participant-Token": _participant_token()}


@schema.parametrize()
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])
def test_no_server_errors(case):
    case.call_and_validate(headers=HEADERS, checks=[not_a_server_error])
