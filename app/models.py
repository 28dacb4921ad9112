"""The database schema (SQLAlchemy 2.0 declarative models; Alembic owns the DDL in ``migrations/``).

A session is data, never process memory (docs/design.md): its scenario, fleet, method, seed, every question
shown (with both options) and every answer in order. ``sessions.state`` is the learner state after the last
active answer, a cache that spares a replay; the answers with their queries are the truth, and each answer
keeps the state it produced so an undo goes back one step without recomputing.

Concurrency: ``sessions.revision`` counts state changes (answers, marks and undos). A query is asked at one revision
(``UNIQUE(session_id, revision)``: two workers that compute the next pair at once store one), and an answer is
accepted only by a compare-and-set ``UPDATE ... WHERE revision = <the query's revision>``, so a stale,
repeated or concurrent ``query_id`` records nothing (409).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Integer,
    LargeBinary,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
    false,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator):
    """A timezone-aware UTC timestamp on every backend (SQLite stores it naive; we put the zone back)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is not None:
            value = value.astimezone(UTC)
            if dialect.name == "sqlite":
                value = value.replace(tzinfo=None)
        return value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    pass


class ScenarioRow(Base):
    """A scenario sessions can use: a built-in (rebuilt by name) or an upload (GeoJSON + depot + seed)."""

    __tablename__ = "scenarios"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))  # "builtin" | "upload"
    builtin: Mapped[str | None] = mapped_column(String(32), nullable=True)
    name: Mapped[str] = mapped_column(String(200))
    # Loaded only when asked for (app.catalog): a session row joins its scenario, and an upload of the whole
    # reef is a megabyte of JSON that every request would otherwise decode.
    geojson: Mapped[dict | None] = mapped_column(JSON, nullable=True, deferred=True)
    depot: Mapped[list | None] = mapped_column(JSON, nullable=True)
    seed: Mapped[int] = mapped_column(Integer, default=0)
    n_regions: Mapped[int] = mapped_column(Integer)
    n_points: Mapped[int] = mapped_column(Integer)
    attribution: Mapped[str | None] = mapped_column(Text, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    # What the scenario list shows without building the scenario: a robot's default budget (metres, core's
    # budget rule) and the decays. Nullable because migration 0002 added them to existing rows; the service
    # fills such a row in when it first lists it.
    default_budget_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    gammas: Mapped[list | None] = mapped_column(JSON, nullable=True)
    # The land drawn under its maps (app.land: the shoreline clipped to the scenario's extent when it is
    # created), a GeoJSON geometry. Null until a map of it is first drawn for a built-in (so a server starts
    # without reading the coastline) and for the rows migration 0004 found; then stored. Deferred like the
    # upload: tens of kB that only a map needs.
    land: Mapped[dict | None] = mapped_column(JSON, nullable=True, deferred=True)
    #: How its robots travel (core.geography.sea.TRAVEL): ``water`` keeps ``margin_m`` off the shoreline, ``air``
    #: flies straight (the paper's setting). The server default is ``air``: the rows migration 0006 found were
    #: planned in straight lines, and their sessions' answers were given on those plans.
    travel: Mapped[str] = mapped_column(String(8), default="water", server_default="air")
    margin_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: The placement and water routes (core.geography.sea.pack) that rebuild it without routing again;
    #: a built-in gets it when first built. Deferred: a megabyte on a map of hundreds of regions.
    water: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True, deferred=True)
    #: Who sees an upload (app.services.scenarios): the SHA-256 of its owner's token (the token is never stored;
    #: null for a built-in and the rows migration 0007 found), and ``published``, listed for everyone (set by the
    #: admin; migration 0007 set it on every row it found, so nothing a lab relied on disappeared).
    owner_hash: Mapped[str | None] = mapped_column(String(64), nullable=True, index=True)
    published: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())


class StudyRow(Base):
    """A study: one join link through which many people each start a session with the same settings.

    ``status`` is ``open`` (anyone with the link may join) or ``closed`` (joining is refused; the sessions
    already started go on). The sessions point to it (``sessions.study_id``).
    """

    __tablename__ = "studies"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    label: Mapped[str] = mapped_column(String(200))
    scenario_id: Mapped[str] = mapped_column(ForeignKey("scenarios.id"), index=True)
    robots: Mapped[int] = mapped_column(Integer)
    budgets: Mapped[list] = mapped_column(JSON)
    questions: Mapped[int] = mapped_column(Integer)
    user_model: Mapped[str] = mapped_column(String(16))
    method: Mapped[str] = mapped_column(String(64))
    solver: Mapped[str] = mapped_column(String(64))
    status: Mapped[str] = mapped_column(String(16), default="open")  # "open" | "closed"
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)

    scenario: Mapped[ScenarioRow] = relationship(lazy="joined")


class SessionRow(Base):
    """One elicitation session. ``token_hash`` is the SHA-256 of the bearer token (the token is never stored)."""

    __tablename__ = "sessions"

    id: Mapped[str] = mapped_column(String(40), primary_key=True)
    token_hash: Mapped[str] = mapped_column(String(64))
    scenario_id: Mapped[str] = mapped_column(ForeignKey("scenarios.id"), index=True)
    label: Mapped[str | None] = mapped_column(String(200), nullable=True)
    robots: Mapped[int] = mapped_column(Integer)
    budgets: Mapped[list] = mapped_column(JSON)
    questions: Mapped[int] = mapped_column(Integer)
    user_model: Mapped[str] = mapped_column(String(16))  # "deterministic" | "noisy"
    method: Mapped[str] = mapped_column(String(64))
    solver: Mapped[str] = mapped_column(String(64))
    seed: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(16), default="active")  # "active" | "done" | "converged"
    revision: Mapped[int] = mapped_column(Integer, default=0)
    answered: Mapped[int] = mapped_column(Integer, default=0)
    state: Mapped[dict] = mapped_column(JSON)
    initial_state: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)
    #: The study the session was joined through (None for a session started on its own).
    study_id: Mapped[str | None] = mapped_column(
        ForeignKey("studies.id", name="fk_sessions_study_id_studies"), nullable=True, index=True
    )

    scenario: Mapped[ScenarioRow] = relationship(lazy="joined")


class QueryRow(Base):
    """A question shown: both options (tours as GeoJSON, lengths, features) and which side is the incumbent."""

    __tablename__ = "queries"
    __table_args__ = (UniqueConstraint("session_id", "revision", name="uq_queries_session_revision"),)

    id: Mapped[str] = mapped_column(String(40), primary_key=True)  # the public query_id
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"), index=True)
    k: Mapped[int] = mapped_column(Integer)  # question number, 1-based
    revision: Mapped[int] = mapped_column(Integer)
    incumbent_side: Mapped[str] = mapped_column(String(1))  # "A" | "B"
    options: Mapped[dict] = mapped_column(JSON)  # {"A": {...}, "B": {...}} as the API returns them
    payload: Mapped[dict] = mapped_column(JSON)  # the core query, enough for core to record the answer
    #: The marks the question was asked in the light of (``[region, mark]`` pairs in the order made, as the
    #: learner state holds them); null on the rows migration 0008 found, asked without marks.
    marks: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)


class AnswerRow(Base):
    """An answer in order; ``undone_at`` is set (the row kept) when the person undoes it."""

    __tablename__ = "answers"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"), index=True)
    query_id: Mapped[str] = mapped_column(ForeignKey("queries.id", ondelete="CASCADE"), unique=True)
    k: Mapped[int] = mapped_column(Integer)
    choice: Mapped[str] = mapped_column(String(4))  # "A" | "B" | "same" as clicked
    preferred: Mapped[str] = mapped_column(String(10))  # "incumbent" | "new" | "same"
    state_after: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    undone_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)


class MarkRow(Base):
    """A mark in order: region ``region`` "matters", is "not-of-interest", or (``mark`` null) its mark cleared.

    An event log rather than the current marks, so that an undo takes back the last action, answer or mark, in
    the order they were made: ``revision`` is the session's revision the mark was made at (every answer and
    mark moves it on, so it orders both), ``state_after`` the learner state it produced, and an undo stamps
    ``undone_at`` and keeps the row, as for answers.
    """

    __tablename__ = "marks"
    __table_args__ = (UniqueConstraint("session_id", "revision", name="uq_marks_session_revision"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    session_id: Mapped[str] = mapped_column(ForeignKey("sessions.id", ondelete="CASCADE"), index=True)
    revision: Mapped[int] = mapped_column(Integer)
    region: Mapped[int] = mapped_column(Integer)
    mark: Mapped[str | None] = mapped_column(String(16), nullable=True)  # "matters" | "not-of-interest" | None
    state_after: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow)
    undone_at: Mapped[datetime | None] = mapped_column(UTCDateTime, nullable=True)
