#!/usr/bin/env bash
# Install everything the test suite needs on a fresh machine, then run the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  # Debian's Chromium drives the browser tests (Playwright's own download cannot reach the net here)
  (apt-get install -y -q chromium || (apt-get update -q && apt-get install -y -q chromium)) >/dev/null
fi
if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 && ! command -v initdb >/dev/null 2>&1; then
  # Debian's PostgreSQL server: the database tests also run against a throwaway one (tests/postgres_server.py)
  (apt-get install -y -q postgresql || (apt-get update -q && apt-get install -y -q postgresql)) >/dev/null
fi
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  # Node runs the page modules' lint and unit tests (eslint, tests/js with node --test)
  (apt-get install -y -q nodejs npm || (apt-get update -q && apt-get install -y -q nodejs npm)) >/dev/null
fi
pip install -q torch==2.13.0
# exactly the versions the suite last passed with (requirements/test.lock; refresh: bash scripts/lock.sh)
pip install -q -r requirements/test.lock
pip install -q --no-deps -e .
ruff check .
npm install --no-audit --no-fund --loglevel=error  # eslint for the pages (package.json)
npx eslint webui/static tests/js
npm run --silent typecheck  # tsc checks the pages' JSDoc types (jsconfig.json, tests/js/jsconfig.json); no build step
node --import ./tests/js/static_paths.mjs --test tests/js/
python -m pytest -q --durations=15 "$@"  # the slowest 15 tests, to keep the suite near its 15-minute budget
