"""/admin: server-rendered pages over the admin JSON endpoints, behind a login cookie.

Every value written into a page goes through `esc` (html.escape); URLs are built with
urllib's quote/urlencode and escaped too. Actions are small POST forms that redirect
(303) back with `?error=` or `?notice=`, so a refused action never turns into a 500.
The cookie holds a login session's random id (server.core.admin_auth). Every POST form carries
the session's CSRF token, and a cookie-authenticated POST without it, or from a page of
another origin (another port of the same host included, which SameSite lets through), is
answered 403 and changes nothing.
"""

from __future__ import annotations

import html
import re
from collections.abc import Callable
from datetime import datetime
from typing import Annotated
from urllib.parse import quote, urlencode

from fastapi import APIRouter, File, Form, HTTPException, Request, UploadFile
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from pydantic import ValidationError
from sqlalchemy import select

from server.api.deps import DbDep, SessionDep
from server.api.security import admin_via, client_key, csrf_ok, same_origin
from server.core import models
from server.core.admin_auth import ADMIN_COOKIE, CSRF_FIELD, csrf_token
from server.core.errors import DomainError, NotFound, RateLimited
from server.schemas import StudyEvaluationCreate, StudyState
from server.services import admin as service
from server.services.places import time_out_idle
from server.services.studies import all_studies, study_admin
from server.services.study_store import StudyExists, create_study, join_refusal, protocol_of, study_by_slug
from studies.protocol import ProtocolError
from vsearch_core.envs.specs import SpecError

router = APIRouter(prefix="/admin", include_in_schema=False)

EXPORT_TABLES = ("participants", "episodes", "steps", "events", "trials")
PROTOCOL_MAX = 60 * 1024  # under the server's body limit for non-upload requests (64 KiB)


def esc(value) -> str:
    return html.escape("" if value is None else str(value), quote=True)


def _study_url(slug: str, **query) -> str:
    url = f"/admin/studies/{quote(slug, safe='')}"
    query = {k: v for k, v in query.items() if v}
    return f"{url}?{urlencode(query)}" if query else url


def _see(url: str) -> RedirectResponse:
    return RedirectResponse(url, status_code=303)


POST_FORM = re.compile(r'(<form method="post"[^>]*>)')  # only markup of ours: page data is escaped


def _page(title: str, body: str, *, request: Request | None = None, status: int = 200,
          headers: dict[str, str] | None = None) -> HTMLResponse:
    """A page; with the request of a cookie login, its logout button, and every POST form of it
    carries the session's CSRF token (added here, so that no form can go without)."""
    session_id = request.cookies.get(ADMIN_COOKIE) if request is not None and admin_via(request) == "cookie" else None
    logout = ('<form method="post" action="/admin/logout" class="inline">'
              '<button type="submit" class="secondary small" data-testid="logout">Log out</button></form>'
              if request is not None else "")
    if session_id:
        hidden = f'<input type="hidden" name="{CSRF_FIELD}" value="{esc(csrf_token(session_id))}">'
        body = POST_FORM.sub(lambda m: m.group(1) + hidden, body)
        logout = POST_FORM.sub(lambda m: m.group(1) + hidden, logout)
    text = f"""<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <meta name="viewport" content="width=device-width, initial-scale=1">
  <title>{esc(title)} · vsearch admin</title>
  <link rel="icon" type="image/png" href="/static/favicon.png">
  <link rel="stylesheet" href="/static/style.css">
  <link rel="stylesheet" href="/static/admin.css">
  <script type="module" src="/static/admin.js"></script>
</head>
<body>
  <header class="site">
    <a class="brand" href="/">vsearch</a>
    <nav><a href="/admin">Admin</a><a href="/results">Results</a><a href="/docs">API docs</a></nav>
    {logout}
  </header>
  <main class="admin">
{body}
  </main>
</body>
</html>
"""
    # admin data: never cached by the browser or a proxy
    return HTMLResponse(text, status_code=status, headers={"Cache-Control": "no-store", **(headers or {})})


def _messages(error: str | None, notice: str | None) -> str:
    out = ""
    if error:
        out += f'<p class="error admin-message" role="alert" data-testid="admin-error">{esc(error)}</p>\n'
    if notice:
        out += f'<p class="notice admin-message" data-testid="admin-notice">{esc(notice)}</p>\n'
    return out


def _detail(err: Exception) -> str:
    if isinstance(err, (HTTPException, DomainError)):
        return str(err.detail)
    if isinstance(err, ValidationError):
        return "; ".join(f"{'.'.join(str(x) for x in e.get('loc', ()))}: {e.get('msg', 'invalid')}".lstrip(": ")
                         for e in err.errors()[:3])
    return str(err)


def _when(value: datetime | None) -> str:
    return value.strftime("%Y-%m-%d %H:%M") if value else ""


def _num(stat: dict | None, digits: int = 3) -> str:
    """`mean ± std` of a metric summary, or a dash."""
    if not stat or stat.get("mean") is None:
        return "—"
    mean = f"{stat['mean']:.{digits}f}"
    return mean if stat.get("std") is None else f"{mean} ± {stat['std']:.{digits}f}"


def _n(count: int, noun: str) -> str:
    return f"{count} {noun}" + ("" if count == 1 else "s")


def _yes(value: bool) -> str:
    return "yes" if value else "no"


# --- login -------------------------------------------------------------------------------------------------


def _login_page(request: Request, error: str | None = None, status: int = 200,
                headers: dict[str, str] | None = None) -> HTMLResponse:
    body = f"""<h1>Admin</h1>
{_messages(error, None)}<form method="post" action="/admin/login" class="card login" data-testid="login-form">
  <label for="token">Admin token</label>
  <input type="password" id="token" name="token" autocomplete="current-password" required autofocus>
  <button type="submit">Log in</button>
</form>
<p class="muted">The admin token is the server's <code>VSEARCH_ADMIN_TOKEN</code>; when that is not set,
<code>vsearch serve</code> generates one on its first start and prints it (it is also written to
<code>admin-token</code> in the server's data folder; <code>vsearch admin-token --reset</code> makes a new one).</p>"""
    return _page("Log in", body, status=status, headers=headers)


def _secure(request: Request) -> bool:
    forwarded = request.headers.get("x-forwarded-proto", "").split(",")[0].strip().lower()
    return request.url.scheme == "https" or forwarded == "https"


def _cross_site(request: Request) -> HTMLResponse:
    why = ("This request did not come from this server’s own admin page (or its form token was missing "
           "or old), so nothing was done. Reload the admin page and try again.")
    body = f'{_messages(why, None)}<p><a href="/admin">Admin</a></p>'
    return _page("Refused", body, status=403)


def _guard(request: Request, csrf: str) -> Response | None:
    """None when a POST may go on: the bearer token, or a login cookie with its CSRF token sent from
    this server's own page. Otherwise what to answer (the login form, or 403), having done nothing."""
    via = admin_via(request)
    if via is None:
        return _see("/admin")
    if via == "cookie" and not csrf_ok(request, csrf):
        return _cross_site(request)
    return None


Csrf = Annotated[str, Form(alias=CSRF_FIELD, max_length=128)]


@router.post("/login")
def login(request: Request, token: Annotated[str, Form(max_length=512)] = "") -> Response:
    # no session yet to bind a token to: a login must come from the login page itself, so that
    # another page cannot log the browser in as someone else
    if not same_origin(request):
        return _cross_site(request)
    auth = request.app.state.admin_auth
    try:
        right = auth.verify(token, client_key(request))
    except RateLimited as err:
        return _login_page(request, f"Too many attempts; try again in {err.retry_after} s.", status=429,
                           headers={"Retry-After": str(err.retry_after)})
    if not right:
        return _login_page(request, "That token is not right.", status=401)
    auth.logout(request.cookies.get(ADMIN_COOKIE))  # an earlier login in this browser ends
    response = _see("/admin")
    response.set_cookie(ADMIN_COOKIE, auth.login(client_key(request)), max_age=int(auth.max_s), httponly=True,
                        samesite="strict", secure=_secure(request), path="/")
    return response


@router.post("/logout")
def logout(request: Request, csrf: Csrf = "") -> Response:
    if admin_via(request) == "cookie":
        if not csrf_ok(request, csrf):
            return _cross_site(request)
        request.app.state.admin_auth.logout(request.cookies.get(ADMIN_COOKIE))
    response = _see("/admin")
    response.delete_cookie(ADMIN_COOKIE, path="/", httponly=True, samesite="strict", secure=_secure(request))
    return response


# --- the studies -------------------------------------------------------------------------------------------


def _index(request: Request, session, *, error: str | None = None, notice: str | None = None,
           protocol: str = "", status: int = 200) -> HTMLResponse:
    rows = []
    for s in all_studies(session):
        state = s.state + ("" if s.open or s.state != "open" else " (full)")
        rows.append(
            f'<tr><td><a href="{esc(_study_url(s.slug))}">{esc(s.slug)}</a></td><td class="text">{esc(s.title)}</td>'
            f"<td>{esc(s.env)}</td><td>{esc(state)}</td><td>{_yes(s.preview)}</td><td>{_yes(s.published)}</td>"
            f"<td>{esc(s.participants)}</td><td>{esc(s.completed)}</td><td>{esc(s.counting)}</td>"
            f"<td>{esc(s.excluded)}</td><td>{esc(s.withdrawn)}</td></tr>")
    table = ("\n".join(rows) if rows else '<tr><td colspan="11" class="muted">no studies yet</td></tr>')
    body = f"""<h1>Studies</h1>
{_messages(error, notice) if status == 200 else ""}<table class="results admin-table" data-testid="studies-table">
  <thead><tr><th>Slug</th><th>Title</th><th>Env</th><th>State</th><th>Preview</th><th>Published</th>
    <th>Participants</th><th>Completed</th><th title="complete participants in the human rows">Counting</th>
    <th>Excluded</th><th>Withdrawn</th></tr></thead>
  <tbody>
{table}
  </tbody>
</table>
<h2 id="create">Create a study</h2>
{_messages(error, None) if status != 200 else ""}<form method="post" action="/admin/studies" enctype="multipart/form-data"
      class="card create" data-testid="create-form">
  <p class="muted">A protocol TOML file (see <code>studies/protocols/demo.toml</code> and docs/STUDIES.md), chosen or
    pasted; a chosen file wins over the text.</p>
  <label for="protocol_file">Protocol file</label>
  <input type="file" id="protocol_file" name="protocol_file" accept=".toml">
  <label for="protocol">or its text</label>
  <textarea id="protocol" name="protocol" rows="14" spellcheck="false">{esc(protocol)}</textarea>
  <button type="submit">Create</button>
</form>"""
    return _page("Studies", body, request=request, status=status)


@router.get("")
def index(request: Request, session: SessionDep, error: str | None = None, notice: str | None = None) -> Response:
    if admin_via(request) is None:
        return _login_page(request)
    return _index(request, session, error=error, notice=notice)


@router.post("/studies")
def create(request: Request, db: DbDep, session: SessionDep,
           protocol: Annotated[str, Form()] = "",
           protocol_file: Annotated[UploadFile | None, File()] = None, csrf: Csrf = "") -> Response:
    if (refused := _guard(request, csrf)) is not None:
        return refused
    text = protocol
    if protocol_file is not None:
        raw = protocol_file.file.read(PROTOCOL_MAX + 1)
        if raw:  # an empty file input arrives as an empty file
            try:
                text = raw.decode("utf-8-sig")
            except UnicodeDecodeError:
                return _index(request, session, error="the protocol file is not UTF-8 text", protocol=protocol,
                              status=422)
    if not text.strip():
        return _index(request, session, error="choose a protocol file or paste its text", status=422)
    if len(text) > PROTOCOL_MAX:
        return _index(request, session, error=f"the protocol is longer than {PROTOCOL_MAX} characters",
                      status=422)
    try:
        study = create_study(db, session, text)
    except ProtocolError as err:
        return _index(request, session, error=f"invalid protocol: {err}", protocol=text, status=422)
    except StudyExists as err:
        return _index(request, session, error=f"a study with slug {err} already exists", protocol=text, status=409)
    return _see(_study_url(study.slug, notice=f"created study {study.slug}"))


# Prolific's URL placeholders: the panel fills them in for each participant
PROLIFIC_QUERY = "PROLIFIC_PID={{%PROLIFIC_PID%}}&STUDY_ID={{%STUDY_ID%}}&SESSION_ID={{%SESSION_ID%}}"


def _site(request: Request) -> str:
    """This server's address as a participant's browser reaches it (the proxy's scheme, where one says)."""
    base = str(request.base_url).rstrip("/")
    forwarded = request.headers.get("x-forwarded-proto", "").split(",")[0].strip().lower()
    if forwarded in ("http", "https") and not base.startswith(forwarded + "://"):
        base = forwarded + base[base.index("://"):]
    return base


def _copy(text: str, testid: str) -> str:
    return f'<code class="copy" data-testid="{esc(testid)}">{esc(text)}</code>'


def _panel_section(request: Request, study) -> str:
    """What to paste into the panel: the study URL with its placeholders, the completion URL and codes."""
    p = protocol_of(study)
    play = f"{_site(request)}/play/{quote(study.slug, safe='')}"
    fixed = p.completion_code
    if p.redirect_url and fixed:
        completion_url = _copy(p.redirect_url.replace("{code}", fixed), "panel-completion-url")
    elif p.redirect_url:
        completion_url = (_copy(p.redirect_url, "panel-completion-url") + ' <span class="muted">(<code>{code}</code> '
                          "becomes each participant's own random code)</span>")
    else:
        completion_url = ('<span class="muted" data-testid="panel-completion-url">none: the protocol sets no '
                          "<code>redirect_url</code>, so participants see their code and go back to the panel "
                          "themselves</span>")
    code = (_copy(fixed, "panel-completion-code") if fixed else
            '<span class="muted" data-testid="panel-completion-code">a random code per participant (Prolific '
            "checks one fixed code: set <code>completion_code</code> in the protocol)</span>")
    others = []
    random = "none set: each participant gets a random code of their own"
    for label, value, testid, unset in (
            ("No consent", p.decline_code, "panel-decline-code", random),
            ("Withdrawn", p.withdraw_code, "panel-withdraw-code", random),
            ("Screened out (phone, small window)", p.screen_out_code, "panel-screen-out-code",
             "none set: the page asks them to return the submission, with no code")):
        others.append(f"<tr><th>{esc(label)}</th><td>"
                      + (_copy(value, testid) if value else f'<span class="muted" data-testid="{testid}">{esc(unset)}</span>')
                      + "</td></tr>")
    return f"""<section class="card panel-links" data-testid="panel-links"><h2>Recruiting on a panel</h2>
<table class="metrics">
  <tr><th>Study URL (Prolific)</th><td>{_copy(f"{play}?{PROLIFIC_QUERY}", "panel-url")}</td></tr>
  <tr><th>Other panels</th><td>{_copy(f"{play}?pid=", "panel-url-pid")}<span class="muted"> and the participant's
    id (MTurk's <code>workerId</code>, <code>assignmentId</code> and <code>hitId</code> are read as well)</span></td></tr>
  <tr><th>Completion URL</th><td>{completion_url}</td></tr>
  <tr><th>Completion code</th><td>{code}</td></tr>
  {"".join(others)}
</table>
<p class="muted small">Paste the study URL into the panel as it is: the panel puts each participant's ids in place of
  the <code>{{{{%...%}}}}</code> placeholders. A participant's <code>SESSION_ID</code> lets them resume from another
  browser; only its hash is stored.</p></section>"""


def _study_or_404(request: Request, session, slug: str):
    try:
        return study_by_slug(session, slug), None
    except NotFound as err:
        body = f'{_messages(err.detail, None)}<p><a href="/admin">All studies</a></p>'
        return None, _page("No such study", body, request=request, status=404)


def _human_card(human: dict | None) -> str:
    if human is None:
        inner = '<p class="muted">no complete participants yet</p>'
    else:
        inner = (f'<table class="metrics"><tr><th>Runs</th><td data-testid="human-runs">{esc(human["runs"])}</td></tr>'
                 f'<tr><th>Trials each</th><td>{esc(human["episodes"])}</td></tr>'
                 f'<tr><th>SPL</th><td>{esc(_num(human["spl"]))}</td></tr>'
                 f'<tr><th>Success</th><td>{esc(_num(human["success"]))}</td></tr>'
                 f'<tr><th>Length</th><td>{esc(_num(human["length"], 1))}</td></tr></table>')
    return (f'<section class="card" data-testid="human-row"><h2>Human row</h2>{inner}'
            '<p class="muted small">Complete participants only: preview, excluded and withdrawn ones never '
            "count.</p></section>")


def _post_button(action: str, label: str, fields: dict[str, str], *, secondary: bool = False,
                 confirm: str | None = None, testid: str | None = None) -> str:
    hidden = "".join(f'<input type="hidden" name="{esc(k)}" value="{esc(v)}">' for k, v in fields.items())
    # asked by /static/admin.js: the policy (server.api.headers) runs no inline handlers
    on_submit = f' data-confirm="{esc(confirm)}"' if confirm else ""
    tid = f' data-testid="{esc(testid)}"' if testid else ""
    cls = ' class="secondary small"' if secondary else ' class="small"'
    return (f'<form method="post" action="{esc(action)}" class="inline"{on_submit}>{hidden}'
            f'<button type="submit"{cls}{tid}>{esc(label)}</button></form>')


CLIENT_WORDS = {"page": "the play page", "viser": "the 3D viewer (vsearch view --play --study)",
                "either": "the play page or the 3D viewer"}


def _client_note(client: str | None) -> str:
    return "" if client in (None, "page") else f" ({client})"


def _participants_section(session, study) -> str:
    people = service.list_participants(session, study=study.slug)
    replays: dict[str, list[tuple[str, int, str, str | None]]] = {}
    for who, kind, index, replay_id, client in session.execute(
            select(models.Episode.participant_id, models.Episode.kind, models.Episode.index, models.Episode.replay_id,
                   models.Episode.client)
            .join(models.Participant, models.Participant.id == models.Episode.participant_id)
            .where(models.Participant.study_id == study.id, models.Episode.replay_id.is_not(None))
            .order_by(models.Episode.kind, models.Episode.index)):
        replays.setdefault(who, []).append((kind, index, replay_id, client))
    rows = []
    for p in people:
        base = f"/admin/participants/{quote(p.participant_id, safe='')}"
        status = esc(p.status) + (f'<div class="reason">{esc(p.status_reason)}</div>' if p.status_reason else "")
        flags = "".join(f'<span class="badge flag">{esc(f)}</span>' for f in p.flags) or '<span class="muted">—</span>'
        # each episode says the front end that played it when that was not the page (the viser viewer)
        links = " ".join(f'<a href="/replays/{esc(quote(r, safe=""))}" data-client="{esc(client or "page")}">'
                         f'{esc(kind)} {esc((index or 0) + 1)}{esc(_client_note(client))}</a>'
                         for kind, index, r, client in replays.get(p.participant_id, [])) or '<span class="muted">—</span>'
        actions = []
        if p.status == models.Status.EXCLUDED:
            actions.append(_post_button(f"{base}/restore", "Restore", {}, secondary=True, testid="restore"))
        elif p.status not in (models.Status.WITHDRAWN, models.Status.DECLINED, models.Status.TIMED_OUT):
            actions.append(f'<form method="post" action="{esc(base)}/exclude" class="inline exclude">'
                           '<input type="text" name="reason" placeholder="reason" required maxlength="2000" '
                           'aria-label="reason for the exclusion" data-testid="exclude-reason">'
                           '<button type="submit" class="secondary small" data-testid="exclude">Exclude</button></form>')
        actions.append(_post_button(f"{base}/reset", "Reset", {}, secondary=True, testid="reset",
                                    confirm="Reset this participant? Their data are deleted and they start again."))
        actions.append(_post_button(f"{base}/delete", "Delete data", {}, secondary=True, testid="delete",
                                    confirm="Delete this participant's data? This cannot be undone."))
        rows.append(
            f'<tr data-pid="{esc(p.pid)}" data-participant="{esc(p.participant_id)}">'
            f'<td class="text">{esc(p.pid)}</td><td>{esc(p.condition or "—")}</td><td>{esc(p.phase)}</td>'
            f'<td class="text" data-testid="participant-status">{status}</td><td>{esc(_when(p.created_at))}</td>'
            f'<td>{esc(_when(p.completed_at))}</td><td class="text">{flags}</td><td class="text">{links}</td>'
            f'<td class="text actions">{"".join(actions)}</td></tr>')
    table = "\n".join(rows) if rows else '<tr><td colspan="9" class="muted">nobody has joined yet</td></tr>'
    return f"""<h2>Participants</h2>
<table class="results admin-table" data-testid="participants-table">
  <thead><tr><th>Pid</th><th>Condition</th><th>Phase</th><th>Status</th><th>Created (UTC)</th><th>Completed</th>
    <th>Flags</th><th>Replays</th><th>Actions</th></tr></thead>
  <tbody>
{table}
  </tbody>
</table>"""


def _side(entries: list[dict]) -> tuple[str, str, str]:
    """How many, their mean steps and how many succeeded, for one side of a level's comparison."""
    if not entries:
        return "0", "—", "—"
    steps = sum(e["steps"] for e in entries) / len(entries)
    wins = sum(1 for e in entries if e["success"])
    return str(len(entries)), f"{steps:.1f}", f"{wins}/{len(entries)}"


def _limits_note(compare: dict) -> str:
    """What stops an episode, for people and for agents, so that the columns compare like with like."""
    limit, env_limit = compare["step_limit"], compare["env_max_steps"]
    if limit is not None and limit < env_limit:
        text = (f"Agents play every trial level under the protocol's step limit, as the participants do: an "
                f"episode stops at {limit} steps (the env's own limit is {env_limit}).")
    else:
        text = f"The protocol sets no lower step limit: participants and agents alike stop at the env's {env_limit} steps."
    if compare["time_limit_s"]:
        text += f" The {compare['time_limit_s']:g} s time limit per trial applies to participants only."
    text += (" The humans columns count only the participants of the human row (complete, not excluded); each agent "
             "has columns of its own, from its newest finished evaluation.")
    return f'<p class="muted small" data-testid="compare-limits">{esc(text)}</p>'


def _compare_section(slug: str, compare: dict) -> str:
    human = compare["human"]
    eval_rows = []
    if human is not None:
        eval_rows.append(f'<tr class="human"><td>human</td><td>{esc(_n(human["runs"], "run"))}</td><td></td>'
                         f'<td>{esc(compare["step_limit"] or compare["env_max_steps"])}</td>'
                         f'<td>{esc(_num(human["spl"]))}</td><td>{esc(_num(human["success"]))}</td>'
                         f'<td>{esc(_num(human["length"], 1))}</td></tr>')
    for e in compare["evaluations"]:
        m = e["metrics"] or {}
        progress = f'{e["progress"]["done"]}/{e["progress"]["total"]}'
        cut = e["max_steps"] if e["max_steps"] is not None else ("not recorded" if e["status"] == "done" else "")
        eval_rows.append(f'<tr data-testid="evaluation"><td>{esc(e["agent"])}</td><td>{esc(e["status"])}</td>'
                         f'<td>{esc(progress)}</td><td data-testid="evaluation-step-limit">{esc(cut)}</td>'
                         f'<td>{esc(_num(m.get("spl")))}</td>'
                         f'<td>{esc(_num(m.get("success")))}</td><td>{esc(_num(m.get("length"), 1))}</td></tr>')
    evals = "\n".join(eval_rows) or '<tr><td colspan="7" class="muted">no humans or agents yet</td></tr>'
    agents = [c["agent"] for c in compare["columns"]]
    level_rows = []
    for lv in compare["levels"]:
        humans = lv["humans"]
        cells = [*_side(humans)]
        links = []
        for agent in agents:
            runs = lv["agents"].get(agent, [])
            cells += _side(runs)
            if humans and runs:
                href = "/replays/compare?" + urlencode({"a": humans[0]["replay_id"], "b": runs[0]["replay_id"]})
                links.append(f'<a href="{esc(href)}" data-testid="compare-link">human vs {esc(agent)}</a>')
        tds = "".join(f"<td>{esc(c)}</td>" for c in cells)
        link = " · ".join(links) or '<span class="muted">—</span>'
        level_rows.append(f'<tr data-testid="level" data-level="{esc(lv["level"])}"><td>{esc(lv["trial"] + 1)}</td>'
                          f'<td class="muted" data-testid="level-id">{esc(lv["level"])}</td>{tds}'
                          f'<td class="text">{link}</td></tr>')
    levels = "\n".join(level_rows)
    groups = "".join(f'<th colspan="3" data-testid="agent-column">{esc(a)}</th>' for a in agents)
    subheads = "<th>Runs</th><th>Steps</th><th>Success</th>" * len(agents)
    action = esc(_study_url(slug) + "/evaluations")
    return f"""<h2 id="compare">Humans vs agents on this study's levels</h2>
<form method="post" action="{action}" class="card inline-form" data-testid="evaluation-form">
  <label for="agent">Agent</label> <input type="text" id="agent" name="agent" value="exhaustive" required maxlength="128">
  <label for="runs">Runs</label> <input type="number" id="runs" name="runs" value="3" min="1" max="5" required>
  <button type="submit">Evaluate on the study's levels</button>
  <span class="muted small">runs in the background; reload this page to follow it</span>
</form>
{_limits_note(compare)}
<table class="results admin-table" data-testid="evaluations-table">
  <thead><tr><th>Who</th><th>Status</th><th>Progress</th><th>Step limit</th><th>SPL</th><th>Success</th><th>Length</th></tr></thead>
  <tbody>
{evals}
  </tbody>
</table>
<h3>Per level of the pool</h3>
<table class="results admin-table" data-testid="levels-table">
  <thead><tr><th rowspan="2" title="the level's place in the study's pool, from 1 (not a participant's trial number: each plays the pool in an order of their own)">Pool no.</th><th rowspan="2">Level</th><th colspan="3">Humans</th>{groups}
    <th rowspan="2">Replays</th></tr>
    <tr><th>People</th><th>Steps</th><th>Success</th>{subheads}</tr></thead>
  <tbody>
{levels}
  </tbody>
</table>"""


@router.get("/studies/{slug}")
def study_page(slug: str, request: Request, session: SessionDep, error: str | None = None,
               notice: str | None = None) -> Response:
    if admin_via(request) is None:
        return _see("/admin")
    study, missing = _study_or_404(request, session, slug)
    if missing is not None:
        return missing
    time_out_idle(request.app.state.db, session, study)  # the participants' statuses as the places count them
    s = study_admin(session, study)
    refusal = join_refusal(session, study)
    compare = service.study_comparison(session, study.slug)
    url = _study_url(study.slug)
    if study.state == "open":
        state_button = _post_button(f"{url}/state", "Close", {"state": "closed"}, testid="close")
    else:
        state_button = _post_button(f"{url}/state", "Open", {"state": "open"}, testid="open")
    if study.published:
        publish_button = _post_button(f"{url}/publish", "Unpublish levels", {"published": "false"}, secondary=True,
                                      testid="unpublish")
    else:
        publish_button = _post_button(f"{url}/publish", "Publish levels", {"published": "true"}, secondary=True,
                                      testid="publish",
                                      confirm="Publish the trial levels? Their scenes and replays become public.")
    api = f"/api/studies/{quote(study.slug, safe='')}/export"
    downloads = " ".join(f'<a class="button secondary small" href="{esc(api)}?'
                         f'{esc(urlencode({"format": "csv", "table": t}))}">{esc(t)}.csv</a>' for t in EXPORT_TABLES)
    # each codebook lists the columns of its own format only
    downloads += (f' <a class="button secondary small" href="{esc(api)}?format=codebook&amp;of=csv" '
                  'data-testid="codebook-csv">codebook of the CSV files</a>'
                  f' <a class="button secondary small" href="{esc(api)}?format=json">all tables (JSON)</a>'
                  f' <a class="button secondary small" href="{esc(api)}?format=codebook&amp;of=json" '
                  'data-testid="codebook-json">codebook of the JSON</a>')
    full = f' <span class="muted">({esc(refusal)})</span>' if refusal and study.state == "open" else ""
    body = f"""<p><a href="/admin">← All studies</a></p>
<h1>{esc(s.title)} <span class="muted">({esc(study.slug)})</span></h1>
{_messages(error, notice)}<section class="card study-head">
  <p>State: <strong data-testid="study-state">{esc(study.state)}</strong>{full}
    · preview: {_yes(s.preview)} · levels published: <strong data-testid="study-published">{_yes(s.published)}</strong>
    · {esc(s.env)} {esc(s.grid[0])}×{esc(s.grid[1])}, {esc(s.n_practice)} practice, {esc(_n(s.n_trials, "trial"))}
    · play link: <a href="/play/{esc(quote(study.slug, safe=''))}">/play/{esc(study.slug)}</a>
    · played in: <strong data-testid="study-client">{esc(CLIENT_WORDS[s.client])}</strong></p>
  <p>{state_button} {publish_button}</p>
  <p>Participants {esc(s.participants)} · completed {esc(s.completed)} · counting {esc(s.counting)}
    · excluded {esc(s.excluded)} · withdrawn {esc(s.withdrawn)}</p>
  <p data-testid="places">Places held <strong data-testid="places-held">{esc(s.places_held)}</strong>
    · free <strong data-testid="places-free">{esc("no limit" if s.places_free is None else s.places_free)}</strong>
    · timed out <strong data-testid="places-timed-out">{esc(s.timed_out)}</strong>
    · joined without consent {esc(s.not_consented)} <span class="muted">(a place is taken at consent, and given
    back after {esc(f"{s.place_timeout_min:g}")} min idle)</span>
    · trial levels: {esc(_n(s.n_trials, "trial"))} each from a pool of {esc(s.pool)}, targets shown
    {esc({"trial": "after each trial", "end": "at the end", "never": "never"}[s.reveal])}</p>
</section>
{_panel_section(request, study)}
{_human_card(compare["human"])}
<section class="card"><h2>Downloads</h2><p class="downloads">{downloads}</p>
  <p class="muted small">The codebook names every column's type, unit and meaning.</p></section>
{_participants_section(session, study)}
{_compare_section(study.slug, compare)}"""
    return _page(s.title, body, request=request)


def _act(request: Request, slug: str, action: Callable[[], object], notice: str) -> Response:
    """Run an admin action and go back to the study page, with its refusal as `?error=`."""
    try:
        action()
    except (HTTPException, DomainError, ProtocolError, SpecError, ValidationError, ValueError) as err:
        return _see(_study_url(slug, error=_detail(err)))
    return _see(_study_url(slug, notice=notice))


@router.post("/studies/{slug}/state")
def set_state(slug: str, request: Request, db: DbDep, session: SessionDep,
              state: Annotated[str, Form()] = "", csrf: Csrf = "") -> Response:
    if (refused := _guard(request, csrf)) is not None:
        return refused
    return _act(request, slug, lambda: service.set_study_state(db, session, slug, StudyState(state=state).state),
                f"the study is {state} now")


@router.post("/studies/{slug}/publish")
def set_published(slug: str, request: Request, db: DbDep, session: SessionDep,
                  published: Annotated[str, Form()] = "", csrf: Csrf = "") -> Response:
    if (refused := _guard(request, csrf)) is not None:
        return refused
    on = published == "true"
    return _act(request, slug, lambda: service.set_study_published(db, session, slug, on),
                "the trial levels are public now" if on else "the trial levels are private again")


@router.post("/studies/{slug}/evaluations")
def evaluate(slug: str, request: Request, db: DbDep, session: SessionDep,
             agent: Annotated[str, Form()] = "", runs: Annotated[str, Form()] = "3", csrf: Csrf = "") -> Response:
    if (refused := _guard(request, csrf)) is not None:
        return refused
    state = request.app.state

    def queue():
        try:
            n = int(runs)
        except ValueError:
            raise ValueError("runs must be a whole number from 1 to 5") from None
        body = StudyEvaluationCreate(agent=agent.strip(), runs=n)  # the API's limits on agent and runs
        service.queue_study_evaluation(db, session, state.jobs, state.settings, slug, body.agent, body.runs)

    return _act(request, slug, queue, f"queued an evaluation of {agent.strip()}")


PARTICIPANT_ACTIONS = ("exclude", "restore", "reset", "delete")


@router.post("/participants/{participant_id}/{action}")
def participant_action(participant_id: str, action: str, request: Request, db: DbDep, session: SessionDep,
                       reason: Annotated[str, Form()] = "", csrf: Csrf = "") -> Response:
    if (refused := _guard(request, csrf)) is not None:
        return refused
    p = session.get(models.Participant, participant_id)
    if p is None:
        return _see("/admin?" + urlencode({"error": "no such participant"}))
    slug = session.get(models.Study, p.study_id).slug
    if action not in PARTICIPANT_ACTIONS:
        return _see(_study_url(slug, error=f"unknown action {action!r}"))
    pid = p.pid
    run = {
        "exclude": lambda: service.change_status(db, session, participant_id, models.Status.EXCLUDED, reason),
        "restore": lambda: service.change_status(db, session, participant_id, "restored", None),
        "reset": lambda: service.reset_participant(db, session, participant_id),
        "delete": lambda: service.withdraw_participant(db, session, participant_id),
    }[action]
    done = {"exclude": "excluded", "restore": "restored", "reset": "reset", "delete": "deleted the data of"}[action]
    return _act(request, slug, run, f"{done} {pid}")
