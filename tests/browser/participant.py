"""A scripted participant: real key presses in the page, steered by an oracle that reads
the target cells through the admin API (as the study owner's monitoring could)."""

from __future__ import annotations

import json

from playwright.sync_api import expect

KEYS_ARROWS = {"UP": "ArrowUp", "DOWN": "ArrowDown", "LEFT": "ArrowLeft", "RIGHT": "ArrowRight", "INDICATE": "Space"}
KEYS_WASD = {"UP": "w", "DOWN": "s", "LEFT": "a", "RIGHT": "d", "INDICATE": "Space"}
ACTION_IDS = {"UP": 0, "DOWN": 1, "LEFT": 2, "RIGHT": 3, "INDICATE": 4}


def plan_search(start: list[int], target_cells: list[list[int]]) -> list[str]:
    """Actions that visit every distinct target cell (nearest first) and indicate there once."""
    here = tuple(start)
    left = {tuple(c) for c in target_cells}
    actions: list[str] = []
    while left:
        goal = min(left, key=lambda c: (abs(c[0] - here[0]) + abs(c[1] - here[1]), c))
        dr, dc = goal[0] - here[0], goal[1] - here[1]
        actions += ["DOWN" if dr > 0 else "UP"] * abs(dr)
        actions += ["RIGHT" if dc > 0 else "LEFT"] * abs(dc)
        actions.append("INDICATE")
        here = goal
        left.remove(goal)
    return actions


def participant_id(live_server, slug: str, pid: str) -> str:
    """The opaque participant id of a panel pid, from the admin's participant list."""
    response = live_server.admin.get("/api/admin/participants", params={"study": slug})
    response.raise_for_status()
    for row in response.json():
        if row["pid"] == pid:
            return row["participant_id"]
    raise AssertionError(f"pid {pid} has not joined {slug}: {response.text}")


def export(live_server, slug: str, table: str) -> list[dict]:
    response = live_server.admin.get(f"/api/studies/{slug}/export", params={"format": "json", "table": table})
    response.raise_for_status()
    data = response.json()
    # exactly the documented shape: {"study": slug, "<table>": [rows]}
    assert set(data) == {"study", table} and data["study"] == slug and isinstance(data[table], list), data
    return data[table]


def oracle_episode(live_server, participant: str) -> dict:
    response = live_server.admin.get(f"/api/admin/participants/{participant}/episode")
    response.raise_for_status()
    return response.json()


def wait_for_text(page, testid: str, text: str) -> None:
    page.wait_for_function(
        "([id, want]) => { const el = document.querySelector(`[data-testid=\"${id}\"]`); return el && el.textContent.trim() === want; }",
        arg=[testid, text],
    )


def press_all(page, actions: list[str], keys: dict[str, str]) -> None:
    """Type the actions as fast as Playwright can: the page must queue every one."""
    for action in actions:
        page.keyboard.press(keys[action])


def find_secrets(payload, path: str = "$") -> list[str]:
    """Places in a participant-facing JSON body that reveal a level or targets before the end."""
    found: list[str] = []
    if isinstance(payload, dict):
        for key, value in payload.items():
            where = f"{path}.{key}"
            if key == "level":
                found.append(where)
            elif key == "target_cells" and value is not None and payload.get("done") is not True:
                found.append(where)
            found += find_secrets(value, where)
    elif isinstance(payload, list):
        for i, value in enumerate(payload):
            found += find_secrets(value, f"{path}[{i}]")
    return found


class ResponseRecorder:
    """Every API response the participant's page receives, with its JSON body."""

    def __init__(self, page):
        self.bodies: list[tuple[str, object]] = []
        page.on("response", self.record)

    def record(self, response) -> None:
        if "/api/" not in response.url or response.request.method == "OPTIONS":
            return
        if "json" not in (response.headers.get("content-type") or ""):
            self.bodies.append((response.url, None))
            return
        try:
            self.bodies.append((response.url, json.loads(response.text())))
        except Exception as err:  # a body the browser dropped after a navigation
            self.bodies.append((response.url, f"unreadable: {err}"))

    def reveals(self) -> int:
        """How many bodies carried target cells (allowed once an episode is done)."""
        return sum(1 for _, body in self.bodies if isinstance(body, dict) and body.get("target_cells"))

    def leaks(self) -> list[str]:
        out = []
        for url, body in self.bodies:
            out += [f"{url}: {where}" for where in find_secrets(body)]
        return out


def start_study(page, pid: str, screenshot=None) -> None:
    page.goto(f"/play/demo?pid={pid}")
    expect(page.get_by_test_id("consent-accept")).to_be_visible()
    if screenshot:
        screenshot(page, "play-consent")
    page.get_by_test_id("consent-accept").click()
    expect(page.get_by_test_id("instructions-continue")).to_be_visible()
    examples = page.get_by_test_id("example-scene")
    expect(examples.first).to_be_visible()
    page.wait_for_function(
        "() => [...document.querySelectorAll('[data-testid=example-scene]')].every((img) => img.complete && img.naturalWidth > 0)"
    )
    if screenshot:
        screenshot(page, "play-instructions")
    page.get_by_test_id("instructions-continue").click()
    wait_view_loaded(page)


def wait_view_loaded(page, step: int | None = None) -> None:
    """The view <img> shows a decoded 64×64 picture (of the given step, when given)."""
    page.wait_for_function(
        """(step) => { const img = document.querySelector('[data-testid=view]');
             return img && img.complete && img.naturalWidth === 64 && (step === null || img.dataset.step === String(step)); }""",
        arg=step,
    )
