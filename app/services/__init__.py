"""Sessions and scenarios on one database: the app's only caller of the learning loop in :mod:`core.learning`.

Routes stay thin and each calls one of the services below; they turn database rows into core objects and
back, and build what the pages and exports show. :class:`Services` builds them once per app and wires each to
the ones it calls; they hold no session state, so any worker, before or after a restart, serves any session.
One service per concept, one module each, each taking what it uses in its constructor:

* :mod:`.scenarios`: built-in rows, uploads, what the scenario list shows, a session's settings checked and
  its fleet planned ahead;
* :mod:`.sessions`: starting a session, its token, loading it (uses the scenarios);
* :mod:`.loop`: the current question, answers, marks on regions and undo (compare-and-set on the session's
  revision), the questions' rendered maps (uses the scenarios and sessions);
* :mod:`.results`: the learned estimate, the result and a session's files (uses the scenarios and sessions);
* :mod:`.export`: the admin token and the export of every session (uses the sessions and results);
* :mod:`.studies`: studies (one join link for many sessions), the group's plans and their files (uses the
  scenarios, sessions and results);
* :mod:`.views`: what the question, result, study and admin pages show (uses all of the above);

with :mod:`.types` (what they hand each other), :mod:`.stored` (the catalog on the database), :mod:`.pairs`
(a proposal's two options) and :mod:`.prefetch` (next queries computed ahead). The errors a service raises
are :mod:`app.errors`'.
"""

from __future__ import annotations

from sqlalchemy.orm import Session, sessionmaker

from ..catalog import Catalog
from ..config import Settings
from .export import Admin
from .loop import Loop
from .prefetch import Prefetch
from .results import Results
from .scenarios import Scenarios
from .sessions import Sessions
from .stored import stored_catalog
from .studies import Studies
from .views import Views


class Services:
    """The app's services, built once per app: one catalog, one prefetch and one of each service, shared by
    every route and thread (each cache lives in the one service that owns it, with its lock)."""

    def __init__(self, settings: Settings, factory: sessionmaker[Session], catalog: Catalog | None = None) -> None:
        self.settings = settings
        self.factory = factory
        self.catalog = catalog or stored_catalog(factory)
        self.prefetch = Prefetch(settings.prefetch)
        self.scenarios = Scenarios(settings, factory, self.catalog, self.prefetch)
        self.sessions = Sessions(factory, self.catalog, self.scenarios)
        self.loop = Loop(factory, self.prefetch, self.scenarios, self.sessions)
        self.results = Results(self.scenarios, self.sessions)
        self.admin = Admin(settings, factory, self.sessions, self.results)
        self.studies = Studies(factory, self.catalog, self.scenarios, self.sessions, self.results)
        self.views = Views(self.scenarios, self.sessions, self.loop, self.results, self.admin, self.studies)
