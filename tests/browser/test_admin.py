"""The /admin pages in real Chromium: login, a study made from pasted TOML, an exclusion, an evaluation."""

from __future__ import annotations

import time

import httpx
import pytest
from playwright.sync_api import expect

pytestmark = pytest.mark.browser

LAB = """slug = "lab"
title = "Lab <b>study</b>"
env = "gaussian"
grid = [5, 5]
n_examples = 0
preview = false

[trials]
count = 1
"""


def complete_study(live_server, pid: str) -> str:
    """Join "lab" and finish its one trial through the JSON API, walking to the targets the oracle gives."""
    client = live_server.public
    joined = client.post("/api/studies/lab/participants", json={"pid": pid})
    assert joined.status_code == 201, joined.text
    participant = joined.json()["participant_id"]
    headers = {"X-Participant-Token": joined.json()["token"]}
    assert client.post("/api/session/consent", headers=headers).json()["phase"] == "instructions"
    assert client.post("/api/session/instructions", headers=headers).json()["phase"] == "trials"
    episode = client.post("/api/session/episode", headers=headers).json()
    seq, pos, last = episode["step"], episode["position"], None
    secret = live_server.admin.get(f"/api/admin/participants/{participant}/episode").json()

    def step(action: str) -> dict:
        nonlocal seq
        seq += 1
        r = client.post("/api/session/steps", headers=headers, json={"seq": seq, "action": action})
        assert r.status_code == 200, r.text
        return r.json()

    for r, c in secret["target_cells"]:
        if last is not None and last["done"]:
            break  # a target that shares a cell with an earlier one was found with it
        while pos != [r, c]:
            last = step("DOWN" if pos[0] < r else "UP" if pos[0] > r else "RIGHT" if pos[1] < c else "LEFT")
            pos = last["position"]
        if last is None or not last["done"]:
            last = step("INDICATE")
    assert last["done"] and last["terminated"]
    assert client.post("/api/session/next", headers=headers).json()["phase"] == "complete"
    return participant


def human_results_row(live_server) -> dict:
    rows = live_server.public.get("/api/results").json()["rows"]
    return next(r for r in rows if r["kind"] == "human" and r.get("source") == "study lab")


def test_admin_logs_in_creates_a_study_excludes_a_participant_and_the_human_row_changes(page, live_server, screenshot):
    page.goto("/admin")
    expect(page.get_by_test_id("login-form")).to_be_visible()
    expect(page.locator("main")).to_contain_text("VSEARCH_ADMIN_TOKEN")
    page.get_by_label("Admin token").fill("not-the-token")
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_test_id("admin-error")).to_have_text("That token is not right.")
    assert not page.context.cookies()

    page.get_by_label("Admin token").fill(live_server.admin_token)
    page.get_by_role("button", name="Log in").click()
    expect(page.get_by_test_id("studies-table")).to_contain_text("demo")
    (cookie,) = page.context.cookies()
    assert cookie["name"] == "vsearch_admin" and cookie["httpOnly"] and cookie["sameSite"] == "Strict"
    assert live_server.admin_token not in cookie["value"]

    # a bad protocol: the message above the form, the text kept for fixing
    bad = LAB.replace("count = 1", "count = 0")
    page.locator("#protocol").fill(bad)
    page.get_by_role("button", name="Create").click()
    expect(page.get_by_test_id("admin-error")).to_contain_text("trials.count must be an integer")
    expect(page.locator("#protocol")).to_have_value(bad)
    page.locator("#protocol").fill(LAB)
    page.get_by_role("button", name="Create").click()
    page.wait_for_url("**/admin/studies/lab?**")
    # the title is escaped, never markup
    expect(page.locator("h1")).to_contain_text("Lab <b>study</b>")
    expect(page.get_by_test_id("human-row")).to_contain_text("no complete participants yet")

    first = complete_study(live_server, "P-admin-1")
    second = complete_study(live_server, "P-admin-2")
    page.reload()
    expect(page.get_by_test_id("human-runs")).to_have_text("2")
    rows = page.get_by_test_id("participants-table").locator("tbody tr")
    expect(rows).to_have_count(2)
    row = page.locator(f'tr[data-participant="{first}"]')
    expect(row.locator("a[href^='/replays/']")).to_have_count(1)  # its one trial's replay
    assert human_results_row(live_server)["runs"] == 2

    row.get_by_test_id("exclude-reason").fill("pressed keys at random")
    row.get_by_test_id("exclude").click()
    expect(page.get_by_test_id("admin-notice")).to_contain_text("excluded P-admin-1")
    expect(page.get_by_test_id("human-runs")).to_have_text("1")
    status = page.locator(f'tr[data-participant="{first}"]').get_by_test_id("participant-status")
    expect(status).to_contain_text("excluded")
    expect(status).to_contain_text("pressed keys at random")
    expect(page.locator(f'tr[data-participant="{second}"]').get_by_test_id("participant-status")).to_have_text("complete")
    assert human_results_row(live_server)["runs"] == 1
    admin_json = live_server.admin.get("/api/admin/participants", params={"study": "lab"}).json()
    assert {p["participant_id"]: p["status"] for p in admin_json} == {first: "excluded", second: "complete"}

    # the export links work with the cookie alone
    href = page.get_by_role("link", name="trials.csv").get_attribute("href")
    export = page.request.get(href)
    assert export.status == 200 and "participant_id" in export.text().splitlines()[0]
    assert live_server.public.get(href).status_code == 401

    # an agent on the study's levels, beside the humans
    page.locator("#runs").fill("1")
    page.get_by_role("button", name="Evaluate on the study's levels").click()
    expect(page.get_by_test_id("admin-notice")).to_contain_text("queued an evaluation of exhaustive")
    expect(page.get_by_test_id("evaluations-table")).to_contain_text("exhaustive")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        evaluations = live_server.admin.get("/api/admin/studies/lab/compare").json()["evaluations"]
        if evaluations and evaluations[0]["status"] in ("done", "failed"):
            break
        time.sleep(0.5)
    if evaluations[0]["status"] == "done":
        page.reload()
        link = page.get_by_test_id("compare-link")
        expect(link).to_have_count(1)
        assert link.get_attribute("href").startswith("/replays/compare?a=")
    screenshot(page, "admin-study")
    assert not page.errors

    # not logged in: the study page sends you to the login form
    anonymous = httpx.get(f"{live_server.url}/admin/studies/lab", follow_redirects=False)
    assert anonymous.status_code == 303 and anonymous.headers["location"] == "/admin"
    for cookies in ({}, {"vsearch_admin": "0" * 64}):  # no cookie, or a forged one: the action is not done
        forged = httpx.post(f"{live_server.url}/admin/participants/{first}/restore", cookies=cookies,
                            follow_redirects=False)
        assert forged.status_code == 303 and forged.headers["location"] == "/admin"
    assert human_results_row(live_server)["runs"] == 1
    page.get_by_test_id("logout").click()
    expect(page.get_by_test_id("login-form")).to_be_visible()
    assert not page.context.cookies()
    page.goto("/admin/studies/lab")
    expect(page.get_by_test_id("login-form")).to_be_visible()
    assert page.url.endswith("/admin")
