"""The admin's view: its bearer token, every session, and the export of all of them as JSON or CSV.

The export holds every session's settings, learned weights, answers and marks with timestamps (undone ones
marked; a cleared mark has a null ``mark``) and its current marks; the CSV is the same in long form (``record``
``answer``, ``mark`` or ``weight``). The API and the admin page export the same files.
"""

from __future__ import annotations

import csv
import hmac
import io
import json
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from core import learning

from .. import geo
from ..config import Settings
from ..errors import AdminDisabled, Unauthorized
from ..models import SessionRow
from .results import Results
from .sessions import Sessions, answer_dict, mark_dict
from .tokens import hash_token
from .types import Download

#: The admin export's formats, with their media types.
EXPORT_MEDIA_TYPES: dict[str, str] = {"json": "application/json", "csv": "text/csv; charset=utf-8"}

#: The export's CSV columns. ``estimate`` (which point estimate the weights are, as in the JSON export) and
#: ``study_id`` (the study a session was joined through, empty otherwise) come last, so the columns before
#: them keep the positions they had before they were added; so do ``mark`` and ``marked_at`` (a mark's row: its
#: ``region`` is the region's name, ``undone_at`` when it was taken back, ``mark`` empty for a cleared one).
EXPORT_CSV_COLUMNS = [
    "session_id",
    "label",
    "scenario_id",
    "method",
    "user_model",
    "status",
    "session_created_at",
    "record",
    "question",
    "query_id",
    "choice",
    "preferred",
    "answered_at",
    "undone_at",
    "region",
    "gamma",
    "weight",
    "estimate",
    "study_id",
    "mark",
    "marked_at",
]


class Admin:
    """The admin token and the export of every session."""

    def __init__(
        self, settings: Settings, factory: sessionmaker[Session], sessions: Sessions, results: Results
    ) -> None:
        self.settings = settings
        self.factory = factory
        self.sessions = sessions
        self.results = results

    def check_admin(self, token: str | None) -> None:
        expected = self.settings.admin_token
        if not expected:
            raise AdminDisabled("admin is disabled: no TOURPREF_ADMIN_TOKEN is configured on this server")
        if not token or not hmac.compare_digest(hash_token(token), hash_token(expected)):
            raise Unauthorized("admin routes need 'Authorization: Bearer <admin token>'")

    def is_admin(self, token: str | None) -> bool:
        """Whether ``token`` is the admin token (False when admin is disabled): the scenario routes show the
        admin every scenario."""
        expected = self.settings.admin_token
        return bool(expected and token and hmac.compare_digest(hash_token(token), hash_token(expected)))

    def all_sessions(self) -> list[SessionRow]:
        with self.factory() as db:
            return list(db.scalars(select(SessionRow).order_by(SessionRow.created_at)).all())

    def export(self) -> list[dict[str, Any]]:
        """Every session: settings, learned weights, answers and marks with timestamps (undone ones marked),
        the current marks (``marks``) and every mark made in order (``mark_events``)."""
        out = []
        for sess in self.all_sessions():
            scen = self.sessions.scenario_of(sess)
            names = [r.name for r in scen.regions]
            out.append(
                {
                    **self.sessions.summary(sess),
                    "scenario": sess.scenario.name,
                    "weights": geo.weights_table(scen, self.results.weights(sess)),
                    "estimate": learning.estimate_kind(sess.method),
                    "answers": [answer_dict(a) for a in self.sessions.answers(sess, include_undone=True)],
                    "mark_events": [mark_dict(m, names) for m in self.sessions.mark_events(sess)],
                }
            )
        return out

    def export_csv(self) -> str:
        """The export in long form: one row per answer and one per learned weight, tagged by ``record``."""
        buf = io.StringIO()
        out = csv.writer(buf, lineterminator="\n")
        out.writerow(EXPORT_CSV_COLUMNS)
        for s in self.export():
            head = [
                s["id"],
                s["label"] or "",
                s["scenario_id"],
                s["method"],
                s["user_model"],
                s["status"],
                s["created_at"],
            ]
            for a in s["answers"]:
                out.writerow(
                    head
                    + [
                        "answer",
                        a["question"],
                        a["query_id"],
                        a["choice"],
                        a["preferred"],
                        a["answered_at"],
                        a["undone_at"] or "",
                        "",
                        "",
                        "",
                        s["estimate"],
                        s["study_id"] or "",
                        "",
                        "",
                    ]
                )
            for m in s["mark_events"]:
                out.writerow(
                    head
                    + ["mark", "", "", "", "", "", m["undone_at"] or "", m["name"], "", ""]
                    + [s["estimate"], s["study_id"] or "", m["mark"] or "", m["marked_at"]]
                )
            for w in s["weights"]:
                out.writerow(
                    head
                    + [
                        "weight",
                        "",
                        "",
                        "",
                        "",
                        "",
                        "",
                        w["region"],
                        w["gamma"],
                        f"{w['weight']:.10g}",
                        s["estimate"],
                        s["study_id"] or "",
                        "",
                        "",
                    ]
                )
        return buf.getvalue()

    def export_file(self, fmt: str) -> Download:
        """The export as a file to download, ``json`` (indented) or ``csv``; ``fmt`` is one of EXPORT_MEDIA_TYPES."""
        body = self.export_csv() if fmt == "csv" else json.dumps({"sessions": self.export()}, indent=2)
        return Download(body, EXPORT_MEDIA_TYPES[fmt], f"tourpref-export.{fmt}")
