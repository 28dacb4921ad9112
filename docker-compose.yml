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

  # PostgreSQL instead of SQLite, for more than one worker or machine (docs/reliability.md):
  #   TOURPREF_PG_PASSWORD=... docker compose --profile postgres up --build tourpref-pg   -> http://127.0.0.1:8001
  # The database is not published outside the compose network; its files live on the tourpref-pg volume.
  postgres:
    image: postgres:16
    profiles: ["postgres"]
    environment:
      POSTGRES_USER: tourpref
      POSTGRES_DB: tourpref
      POSTGRES_PASSWORD: ${TOURPREF_PG_PASSWORD:-tourpref}
    volumes:
      - tourpref-pg:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tourpref -d tourpref"]
      interval: 2s
      timeout: 5s
      retries: 30
    restart: unless-stopped

  tourpref-pg:
    build: .
    image: tourpref:latest
    profiles: ["postgres"]
    command: ["tourpref", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    ports:
      - "127.0.0.1:8001:8000"
    environment:
      TOURPREF_DATA_DIR: /data
      TOURPREF_DATABASE_URL: postgresql+psycopg://tourpref:${TOURPREF_PG_PASSWORD:-tourpref}@postgres:5432/tourpref
      TOURPREF_ADMIN_TOKEN: ${TOURPREF_ADMIN_TOKEN:-}
    depends_on:
      postgres:
        condition: service_healthy
    volumes:
      - ../shared/data:/srv/shared/data:ro
    restart: unless-stopped

volumes:
  tourpref-data:
  tourpref-pg:
