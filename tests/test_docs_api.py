"""docs/API.md, the REST contract, lists exactly the routes the app serves: every operation of
its /openapi.json, and the routes kept out of the schema that the pages and their forms call
(the HTML pages, static assets, /admin). A route added to the server without a line in the
contract, or a line left behind after its route went, fails here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from server.api.main import create_app
from server.core.settings import Settings

ROOT = Path(__file__).resolve().parents[1]
API_DOC = ROOT / "docs/API.md"
METHODS = ("GET", "POST", "PUT", "PATCH", "DELETE")
# a route as the contract writes it: `METHOD /path`, a query string or prose after it
DOC_ROUTE = re.compile(rf"`({'|'.join(METHODS)}) (/[^`\s?]*)")
# FastAPI's own pages about the schema, not part of the contract
FRAMEWORK_PATHS = {"/openapi.json", "/docs", "/docs/oauth2-redirect", "/redoc"}


def normalise(path: str) -> str:
    """Parameter names are the doc's to choose (`{id}` for `{replay_id}`), so only their places count."""
    return re.sub(r"\{[^}]*\}", "{}", path)


def documented_routes(text: str) -> set[tuple[str, str]]:
    return {(method, normalise(path)) for method, path in DOC_ROUTE.findall(text)}


def served_routes(routes, prefix: str = "") -> list[tuple[str, str, bool]]:
    """(method, path, in the schema) for every route, through included routers as well.

    FastAPI flattens included routers into the app's routes in some versions and keeps them
    as included-router entries (with the prefix in their include context) in others.
    """
    found = []
    for route in routes:
        original = getattr(route, "original_router", None)
        if original is not None:
            context = route.include_context
            for method, path, schema in served_routes(original.routes, prefix + context.prefix):
                found.append((method, path, schema and context.include_in_schema is not False))
        elif getattr(route, "methods", None):
            for method in route.methods - {"HEAD", "OPTIONS"}:
                found.append((method, prefix + route.path, getattr(route, "include_in_schema", True)))
    return found


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    db = tmp_path_factory.mktemp("api-doc") / "api.db"
    return create_app(Settings(database_url=f"sqlite:///{db}", admin_token="test-admin-token-for-the-api-doc",
                               create_demo=False, agent_workers=0, agent_prewarm=False))


@pytest.fixture(scope="module")
def openapi_routes(app) -> set[tuple[str, str]]:
    with TestClient(app) as client:
        spec = client.get("/openapi.json").json()
    return {(method.upper(), normalise(path)) for path, ops in spec["paths"].items() for method in ops
            if method.upper() in METHODS}


@pytest.fixture(scope="module")
def page_routes(app) -> set[tuple[str, str]]:
    """Routes outside the schema: the pages, their assets and the /admin forms."""
    return {(method, normalise(path)) for method, path, schema in served_routes(app.routes)
            if not schema and path not in FRAMEWORK_PATHS}


def test_the_route_walk_sees_what_the_schema_sees(app, openapi_routes):
    schema = {(m, normalise(p)) for m, p, in_schema in served_routes(app.routes) if in_schema}
    assert schema == openapi_routes


def test_every_api_route_has_a_line_in_the_contract(openapi_routes):
    missing = openapi_routes - documented_routes(API_DOC.read_text())
    assert not missing, f"docs/API.md lacks these routes of /openapi.json: {sorted(missing)}"


def test_every_page_route_has_a_line_in_the_contract(page_routes):
    assert ("GET", "/replays/{}") in page_routes and ("POST", "/admin/login") in page_routes  # the walk works
    missing = page_routes - documented_routes(API_DOC.read_text())
    assert not missing, f"docs/API.md lacks these routes the pages call: {sorted(missing)}"


def test_the_contract_lists_no_route_the_app_lacks(openapi_routes, page_routes):
    extra = documented_routes(API_DOC.read_text()) - openapi_routes - page_routes
    assert not extra, f"docs/API.md lists routes the app does not serve: {sorted(extra)}"


def test_every_url_the_pages_fetch_is_a_documented_route():
    """The scripts and pages under webui/ call only routes the contract lists."""
    documented = {path for _, path in documented_routes(API_DOC.read_text())}
    called = set()
    for file in [*(ROOT / "webui/static").glob("*.js"), *(ROOT / "webui/pages").glob("*.html")]:
        for url in re.findall(r"[\"'`](/(?:api|replays|play|results|static|admin)[^\"'`\s]*)", file.read_text()):
            path = re.sub(r"\$\{[^}]*\}", "{}", url.split("?")[0])
            if path.startswith("/static/"):
                path = "/static/{}"
            called.add((file.name, normalise(path).rstrip("/") or "/"))
    assert len(called) >= 20, called  # a broken extractor finds nothing
    patterns = [re.compile(re.escape(path).replace(r"\{\}", "[^/]+") + "$") for path in documented]
    undocumented = sorted((name, path) for name, path in called
                          if path not in documented and not any(p.match(path) for p in patterns))
    assert not undocumented, f"webui calls routes docs/API.md does not list: {undocumented}"
