"""The real-uvicorn tests (tests/test_server_e2e.py: the HTTP round trip, kill -9 in the middle
of steps, two worker processes) against a throwaway PostgreSQL server. Skipped, with the
reason, where PostgreSQL cannot start."""

from __future__ import annotations

import inspect

import pytest
import test_server_e2e
from postgres_server import new_database, postgres  # noqa: F401  (a fixture)

for _name, _test in vars(test_server_e2e).items():
    if _name.startswith("test_") and callable(_test) and "db_url" in inspect.signature(_test).parameters:
        globals()[_name] = _test


@pytest.fixture
def db_url(tmp_path, postgres, monkeypatch):
    monkeypatch.setenv("VSEARCH_DATA_DIR", str(tmp_path / "data"))  # else ./vsearch-data beside the server's cwd
    return new_database(postgres)
