import os

# keep torch and BLAS from oversubscribing the two CI cores while tests run
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def playwright_driver():
    """One Playwright driver per test session: its sync API cannot be started twice at once."""
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        yield p
