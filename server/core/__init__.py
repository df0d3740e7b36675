"""Infrastructure: database, migrations, settings, the live-engine cache, limits, the h11 protocol, files, logs."""
