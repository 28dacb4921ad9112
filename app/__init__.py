"""TourPref web application: FastAPI + SQLAlchemy (SQLite by default) on top of :mod:`core`."""
