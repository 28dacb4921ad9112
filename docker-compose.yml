# TourPref with its SQLite file on a named volume. Settings are the README's (docs/app.md lists them all):
#   docker compose up --build          -> http://127.0.0.1:8000
#   TOURPREF_ADMIN_TOKEN=... docker compose up   enables /admin and /api/v1/admin/export
# The 17-zone GBR scenario appears when ../shared/data is present next to the repository (mounted read-only;
# core reads it by path as <repo>/../shared/data).
services:
  tourpref:
    build: .
    image: tourpref:latest
    ports:
      - "127.0.0.1:8000:8000"
    environment:
      TOURPREF_DATA_DIR: /data
      TOURPREF_DATABASE_URL: sqlite:////data/tourpref.sqlite3
      TOURPREF_ADMIN_TOKEN: ${TOURPREF_ADMIN_TOKEN:-}
    volumes:
      - tourpref-data:/data
      - ../shared/data:/srv/shared/data:ro
    restart: unless-stopped

volumes:
  tourpref-data:
