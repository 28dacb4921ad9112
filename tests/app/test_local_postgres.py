"""The PostgreSQL test server itself: a real server that hands out separate, empty databases."""

from __future__ import annotations

import sqlalchemy as sa


def test_postgres_databases_are_real_and_separate(postgres):
    a, b = postgres.url(), postgres.url()
    assert a != b
    ea, eb = sa.create_engine(a), sa.create_engine(b)
    try:
        with ea.begin() as conn:
            conn.execute(sa.text("CREATE TABLE t (x int)"))
            conn.execute(sa.text("INSERT INTO t VALUES (41), (1)"))
        with ea.connect() as conn:
            assert conn.execute(sa.text("SELECT sum(x) FROM t")).scalar() == 42
        with eb.connect() as conn:
            assert (
                conn.execute(sa.text("SELECT count(*) FROM information_schema.tables WHERE table_name = 't'")).scalar()
                == 0
            )
            assert conn.execute(sa.text("SELECT version()")).scalar().startswith("PostgreSQL")
    finally:
        ea.dispose()
        eb.dispose()
