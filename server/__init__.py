"""The vsearch web server: a FastAPI app over vsearch_core and studies, on SQLAlchemy.

Three layers, each importing only the ones below it (tests/test_layers.py checks it):
- `api/`: HTTP. The app factory (main.py), one router per resource (routers/), dependencies,
  request security (admin bearer or cookie, CSRF), security headers, the hand-written key-press routes;
- `services/`: the domain. Episodes, the participant's session flow, studies, admin, scenes, the step
  transaction, recording, places, agents, evaluation jobs; plain values in, domain errors out;
- `core/`: infrastructure. Database and lock files, models, migrations, group commit, settings,
  caches, the live-engine cache, limits and shared quotas, the h11 protocol, files, logs, admin credentials.
`schemas.py` holds the request and response shapes both upper layers speak; `cli.py` is `vsearch serve`,
`vsearch study` and `vsearch db`; `testing.py` starts a real server for tests and benchmarks.
"""
