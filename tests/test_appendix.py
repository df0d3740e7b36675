"""The appendix figures in the product: the visited/unvisited probe, and the route that serves the committed PNGs."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import httpx
import numpy as np
import pytest

from server.api.routers.results import APPENDIX_DIR
from server.testing import ServerProcess
from vsearch_core.experiments.probe import cells_of, probe_accuracy
from vsearch_core.experiments.sweep_figures import FIGURES as SWEEP_FIGURES

APPENDIX = ("appendix-b-search-paths", "appendix-c-memory")


def synthetic_cells(rng, n: int, direction: np.ndarray):
    """Cells whose label sits in one high-variance direction, hidden among low-variance noise."""
    y = rng.random(n) < 0.3
    x = rng.normal(0, 0.1, (n, len(direction)))
    x += np.where(y, 2.0, -2.0)[:, None] * direction / np.linalg.norm(direction)
    return x, y


def test_probe_finds_a_separating_direction_and_no_more():
    rng = np.random.default_rng(0)
    direction = rng.normal(size=8)
    train, test = synthetic_cells(rng, 600, direction), synthetic_cells(rng, 600, direction)
    result = probe_accuracy(*train, *test)
    assert result.accuracy == 1.0 and result.balanced == 1.0
    assert result.majority == pytest.approx(1 - test[1].mean())
    assert result.visited_share == pytest.approx(test[1].mean())
    # labels unrelated to the cells: the probe can do no better than the majority class
    noise = probe_accuracy(train[0], rng.random(600) < 0.3, test[0], rng.random(600) < 0.3)
    assert abs(noise.accuracy - noise.majority) < 0.06 and abs(noise.balanced - 0.5) < 0.06


def test_cells_of_marks_the_cells_the_agent_stood_on():
    memory = np.zeros((3, 2, 2, 3))
    memory[-1, :, 0, 0] = 1.0
    memory[-1, :, 1, 2] = -1.0
    record = SimpleNamespace(memory=memory, positions=[(0, 0), (1, 2), (1, 1)])  # ends on (1, 1), never written
    x, y = cells_of([record])
    assert x.shape == (6, 2)
    assert y.tolist() == [1, 0, 0, 0, 0, 1]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("appendix")
    proc = ServerProcess(f"sqlite:///{tmp / 'appendix.db'}", extra_env={"VSEARCH_RUNS_DIR": str(tmp / "runs")})
    proc.start(timeout=120)
    try:
        yield proc
    finally:
        proc.stop()


def test_results_list_and_serve_the_committed_appendix_figures(server):
    with httpx.Client(base_url=server.url, timeout=30) as client:
        listed = client.get("/api/results").json()["appendix"]
        assert [f["url"] for f in listed] == [f"/api/results/appendix/{name}.png" for name in APPENDIX]
        for figure in listed:
            r = client.get(figure["url"])
            assert r.status_code == 200 and r.headers["content-type"] == "image/png"
            assert r.content[:4] == b"\x89PNG" and len(r.content) < 300_000
        for name in ("table-4-1", "appendix-b", "paths-random", "..%2Fresults%2Fappendix-c-memory"):
            r = client.get(f"/api/results/appendix/{name}.png")
            assert r.status_code == 404, name
            if "%" not in name:  # a name that reaches the route is told which figures there are
                assert "appendix-c-memory" in r.json()["detail"]


def test_results_list_and_serve_figs_4_1_and_4_2_only_where_they_are_drawn(server):
    drawn = [name for name in SWEEP_FIGURES if (APPENDIX_DIR / f"{name}.png").is_file()]
    with httpx.Client(base_url=server.url, timeout=30) as client:
        listed = client.get("/api/results").json()["figures"]
        assert [f["url"] for f in listed] == [f"/api/results/figures/{name}.png" for name in drawn]
        for figure in listed:  # the caption carries the budget beside the thesis's
            assert "steps per trial" in figure["caption"] and "the thesis: 25M" in figure["caption"]
            r = client.get(figure["url"])
            assert r.status_code == 200 and r.content[:4] == b"\x89PNG"
        for name in ["appendix-b-search-paths", "figure-4-3", *(n for n in SWEEP_FIGURES if n not in drawn)]:
            r = client.get(f"/api/results/figures/{name}.png")
            assert r.status_code == 404 and "vsearch experiment plot" in r.json()["detail"], name


def test_results_page_shows_the_appendix_figures(server, playwright_driver):
    chromium = Path("/usr/bin/chromium")
    if not chromium.exists():
        pytest.skip(f"{chromium} is missing")
    browser = playwright_driver.chromium.launch(executable_path=str(chromium), args=["--no-sandbox", "--disable-gpu"])
    try:
        page = browser.new_page()
        page.goto(f"{server.url}/results")
        figures = page.locator("[data-testid=appendix] img")
        figures.first.wait_for(timeout=15_000)
        assert figures.count() == len(APPENDIX)
        sweeps = page.locator("[data-testid=sweep-figures]")  # Figs 4.1 and 4.2, or how to draw them
        drawn = [name for name in SWEEP_FIGURES if (APPENDIX_DIR / f"{name}.png").is_file()]
        assert sweeps.locator("img").count() == len(drawn)
        if not drawn:
            assert "vsearch experiment plot" in sweeps.inner_text()
        for i in range(figures.count()):
            figures.nth(i).scroll_into_view_if_needed()
            page.wait_for_function("img => img.complete && img.naturalWidth > 0", arg=figures.nth(i).element_handle())
    finally:
        browser.close()
