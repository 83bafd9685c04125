"""The web operator console and REST API (FastAPI, served inside the daemon)."""
