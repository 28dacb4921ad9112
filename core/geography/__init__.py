"""Geography of a scenario: the shoreline it is planned and drawn around (:mod:`core.geography.shoreline`),
the gnomonic plane in which routes are straight (:mod:`core.geography.gnomonic`), and the routes over water that
keep clear of land (:mod:`core.geography.water`)."""
