"""The browser pages and static assets from webui/ (written separately; served if present)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, PlainTextResponse

router = APIRouter(include_in_schema=False)
WEBUI_DIR = Path(__file__).resolve().parents[3] / "webui"


def _page(name: str):
    path = WEBUI_DIR / "pages" / name
    if not path.is_file():
        return PlainTextResponse(f"the web UI page webui/pages/{name} is not installed on this server; "
                                 "the JSON API is at /api and its docs at /docs", status_code=503)
    return FileResponse(path, media_type="text/html", headers={"Cache-Control": "no-cache"})


# /replays/compare comes before /replays/{replay_id}, which would match it too
PAGES = {
    "/": "home.html",
    "/play/{slug}": "play.html",
    "/play/": "play.html",  # a study link cut short: the page says what a link looks like
    "/play": "play.html",
    "/replays/compare": "replay.html",
    "/replays/{replay_id}": "replay.html",
    "/results": "results.html",
}


def _page_route(name: str):
    def page():
        return _page(name)

    return page


for _path, _name in PAGES.items():
    router.add_api_route(_path, _page_route(_name), methods=["GET"], name=_name.removesuffix(".html"))


STATIC_PATH_MAX = 255


@router.get("/favicon.ico")
def favicon():
    """Browsers ask for /favicon.ico before reading the pages' <link rel=icon>; a PNG does."""
    return FileResponse(WEBUI_DIR / "static" / "favicon.png", media_type="image/png",
                        headers={"Cache-Control": "public, max-age=86400"})


@router.get("/static/{path:path}")
def static(path: str):
    root = (WEBUI_DIR / "static").resolve()
    missing = PlainTextResponse(f"no static file {path[:80]!r}", status_code=404)
    if len(path) > STATIC_PATH_MAX or "\x00" in path or any(ord(ch) < 32 for ch in path):
        return missing  # no such names among the assets; the OS would refuse them with an error
    try:
        target = (root / path).resolve()
        if not target.is_relative_to(root) or not target.is_file():
            return missing
    except (OSError, ValueError):  # a name too long for the file system, and the like
        return missing
    return FileResponse(target, headers={"Cache-Control": "no-cache"})
