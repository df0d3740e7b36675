"""Schemathesis over /openapi.json: generated requests to every operation never get a 5xx."""

from __future__ import annotations

import tempfile
from pathlib import Path

import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from server.main import create_app
from server.settings import Settings

_DIR = Path(tempfile.mkdtemp(prefix="vsearch-schema-"))
app = create_app(Settings(database_url=f"sqlite:///{_DIR / 'schema.db'}", admin_token="schema-admin",
                          runs_dir=_DIR / "runs"))
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


@schema.parametrize()
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large])
def test_no_server_errors(case):
    case.call_and_validate(headers={"Authorization": "Bearer schema-admin"}, checks=[not_a_server_error])
