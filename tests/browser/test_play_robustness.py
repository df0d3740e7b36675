"""The play page under a flaky network, and a study with the visited-cells aid."""

from __future__ import annotations

import pytest
from participant import (
    ACTION_IDS,
    KEYS_ARROWS,
    export,
    oracle_episode,
    participant_id,
    press_all,
    start_study,
    wait_for_text,
    wait_view_loaded,
)
from playwright.sync_api import expect

pytestmark = pytest.mark.browser

AID_STUDY = """
slug = "aid-check"
title = "Visited-cells aid check"
env = "gaussian"
n_examples = 0
visited_aid = true
consent_html = "<p>Test consent.</p>"
instructions_html = "<p>Test instructions.</p>"

[trials]
count = 1
"""


def moves_away_from_edges(position, n: int) -> list[str]:
    row, col = position
    pair = ["DOWN" if row < 5 else "UP", "RIGHT" if col < 5 else "LEFT"]
    return (pair * n)[:n]


def test_lost_answers_and_network_errors_lose_no_press_and_never_double_step(page, live_server):
    pid = "browser-flaky"
    start_study(page, pid)
    participant = participant_id(live_server, "demo", pid)
    episode = oracle_episode(live_server, participant)
    calls = {"n": 0}

    def flaky(route):
        calls["n"] += 1
        if calls["n"] % 3 == 1:
            route.fetch()  # the server takes the step, but its answer never reaches the page
            route.abort("failed")
        elif calls["n"] % 3 == 2:
            route.abort("connectionreset")  # the step never reaches the server
        else:
            route.continue_()

    page.route("**/api/session/steps", flaky)
    moves = moves_away_from_edges(episode["position"], 6)
    press_all(page, moves, KEYS_ARROWS)
    wait_for_text(page, "step-count", str(len(moves)))
    page.unroute("**/api/session/steps")
    assert calls["n"] > len(moves), "the flaky route was never exercised"

    assert oracle_episode(live_server, participant)["step"] == len(moves)
    stored = sorted((row for row in export(live_server, "demo", "steps") if row["episode_id"] == episode["episode_id"]),
                    key=lambda row: row["seq"])
    assert [row["seq"] for row in stored] == list(range(1, len(moves) + 1))
    assert [row["action"] if isinstance(row["action"], int) else ACTION_IDS[row["action"]] for row in stored] == [
        ACTION_IDS[m] for m in moves
    ]
    assert page.errors == []


GRID_PIXEL = """([row, col]) => {
  const canvas = document.querySelector('[data-testid=grid-map]');
  const cell = canvas.width / %d;
  return Array.from(canvas.getContext('2d').getImageData(Math.floor((col + 0.5) * cell), Math.floor((row + 0.5) * cell), 1, 1).data.slice(0, 3));
}"""


def test_visited_cells_aid_shades_where_the_participant_has_been(page, live_server, screenshot):
    response = live_server.admin.post("/api/studies", json={"protocol": AID_STUDY})
    assert response.status_code in (201, 409), response.text
    page.goto("/play/aid-check?pid=browser-aid")
    page.get_by_test_id("consent-accept").click()
    expect(page.get_by_test_id("instructions-continue")).to_have_text("Start the first search")
    page.get_by_test_id("instructions-continue").click()
    wait_view_loaded(page)
    participant = participant_id(live_server, "aid-check", "browser-aid")
    start = oracle_episode(live_server, participant)["position"]
    moves = moves_away_from_edges(start, 2)
    press_all(page, moves, KEYS_ARROWS)
    wait_for_text(page, "step-count", "2")
    page.reload()
    wait_for_text(page, "step-count", "2")  # the shading comes back from the server after a reload
    pixel = GRID_PIXEL % 10
    start_colour = page.evaluate(pixel, start)
    far = [9 if start[0] < 5 else 0, 9 if start[1] < 5 else 0]
    assert page.evaluate(pixel, far) == [255, 255, 255]
    assert start_colour != [255, 255, 255] and start_colour[2] > start_colour[0], start_colour
    screenshot(page, "play-visited-aid")


def test_broken_links_say_what_to_do(page, live_server):
    """Issue 12: /play/ and an unusable pid get advice a participant can act on, not "reload"."""
    page.goto("/play/")
    card = page.get_by_test_id("play-error")
    expect(card).to_contain_text("incomplete")
    expect(card).to_contain_text("/play/<study>?pid=")
    page.goto("/play/demo?pid=" + "x" * 300)  # longer than any panel id
    card = page.get_by_test_id("play-error")
    expect(card).to_contain_text("cannot be used")
    expect(card).not_to_contain_text("Reload")
    assert page.evaluate("() => document.querySelector('link[rel=icon]').href").endswith("/static/favicon.png")


def test_one_request_per_key_press(page, live_server):
    """Issue 12: the step's answer carries the new view, so a press is one round trip, nothing else."""
    pid = "browser-one-trip"
    start_study(page, pid)
    participant = participant_id(live_server, "demo", pid)
    episode = oracle_episode(live_server, participant)
    wait_view_loaded(page, 0)
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url) if "/api/" in r.url else None)
    moves = moves_away_from_edges(episode["position"], 5)
    press_all(page, moves, KEYS_ARROWS)
    wait_for_text(page, "step-count", "5")
    page.wait_for_function("() => document.querySelector('[data-testid=view]').dataset.step === '5'")
    steps = [u for u in requests if u.endswith("/api/session/steps")]
    others = [u for u in requests if u not in steps and "/api/session/events" not in u]  # the event log flushes on its own clock
    assert len(steps) == 5 and others == [], requests  # no view.png, nothing else per press
    src = page.evaluate("() => document.querySelector('[data-testid=view]').src")
    assert src.startswith("data:image/png;base64,")


def test_a_touch_device_is_told_before_consent(browser, live_server):
    """Issue 12: a phone gets a clear message, and no participant is created for it."""
    context = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True,
                                  base_url=live_server.url)
    try:
        phone = context.new_page()
        phone.goto("/play/demo?pid=browser-phone")
        expect(phone.get_by_test_id("device-blocked")).to_contain_text("keyboard")
        expect(phone.get_by_test_id("consent-accept")).to_have_count(0)
    finally:
        context.close()
    rows = live_server.admin.get("/api/admin/participants", params={"study": "demo"}).json()
    assert "browser-phone" not in {r["pid"] for r in rows}


def test_a_second_tab_stops_the_first(page, live_server):
    """Issue 12: the study opened again in another tab; the old tab stops and cannot step."""
    pid = "browser-two-tabs"
    start_study(page, pid)
    wait_view_loaded(page, 0)
    second = page.context.new_page()
    try:
        second.goto(f"/play/demo?pid={pid}")
        expect(page.get_by_test_id("tab-taken-over")).to_be_visible()
        sent: list[str] = []
        page.on("request", lambda r: sent.append(r.url) if r.url.endswith("/api/session/steps") else None)
        page.keyboard.press("ArrowDown")
        page.keyboard.press("Space")
        page.wait_for_timeout(500)
        assert sent == []  # the stale tab sends nothing
        expect(second.get_by_test_id("step-count")).to_have_text("0")
    finally:
        second.close()


def _in_view(page, testid: str) -> bool:
    box = page.get_by_test_id(testid).first.bounding_box()
    size = page.viewport_size
    return box is not None and box["y"] >= 0 and box["y"] + box["height"] <= size["height"] and box["x"] + box["width"] <= size["width"]


@pytest.mark.parametrize("width, height", [(1024, 640), (1366, 768)])
def test_pages_fit_without_scrolling(page, live_server, width, height):
    """Issue 12: at both laptop sizes, every button that moves the study on, the view and the counters are on screen."""
    page.set_viewport_size({"width": width, "height": height})
    page.goto(f"/play/demo?pid=browser-fit-{width}")
    expect(page.get_by_test_id("consent-accept")).to_be_visible()
    assert _in_view(page, "consent-accept"), "consent button below the fold"
    page.get_by_test_id("consent-accept").click()
    expect(page.get_by_test_id("instructions-continue")).to_be_visible()
    page.wait_for_function(  # measure the laid-out page, with its example scenes loaded
        "() => [...document.querySelectorAll('[data-testid=example-scene]')].every((img) => img.complete && img.naturalWidth > 0)")
    boxes = page.evaluate("() => [...document.querySelectorAll('.card > *')].map(e => `${e.tagName}.${e.className} ${Math.round(e.getBoundingClientRect().top)}-${Math.round(e.getBoundingClientRect().bottom)}`)")
    assert _in_view(page, "instructions-continue"), f"the instructions' start button below the fold: {boxes}"
    page.get_by_test_id("instructions-continue").click()
    wait_view_loaded(page)
    for testid in ("view", "step-count", "found-count"):
        assert _in_view(page, testid), f"{testid} below the fold"
