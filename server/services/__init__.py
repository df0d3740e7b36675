"""The domain: plain functions over the database, the live engines and the scenes.

They take plain values (a session, `is_admin: bool`, a client key) and raise the domain errors of
`server.core.errors`, never HTTP; `server.api` calls them and answers (the FastAPI template's shape).
"""
