"""What the routers share: plain functions over the database, the live engines and the scenes.

Routers import deps, schemas and these; never each other (the FastAPI template's shape).
"""
