"""The vsearch web server: a FastAPI app over vsearch_core and studies, on SQLAlchemy."""
