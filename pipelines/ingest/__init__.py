"""Ingesters: users' robot and video formats into LeRobot v3.0 datasets (`efm ingest <format>`)."""
