"""app/config.py: settings from the environment, with clear errors and no secret in their repr."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.config import Settings, SettingsError


def test_defaults_follow_the_readme(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    s = Settings.from_env({})
    assert s.data_dir == tmp_path / "data"
    assert s.database_url == f"sqlite:///{tmp_path / 'data' / 'tourpref.sqlite3'}"
    assert s.admin_token is None and s.map_tiles is None and s.prefetch and s.solver == "local"


def test_environment_overrides() -> None:
    s = Settings.from_env({"TOURPREF_DATA_DIR": "/srv/x", "TOURPREF_DATABASE_URL": "postgresql+psycopg://u:pw@h/db",
                           "TOURPREF_ADMIN_TOKEN": "tok-123", "TOURPREF_MAP_TILES": "OpenStreetMap",
                           "TOURPREF_PREFETCH": "0", "TOURPREF_SOLVER": "local"})
    assert s.data_dir == Path("/srv/x") and s.database_url.startswith("postgresql") and not s.is_sqlite
    assert s.admin_token == "tok-123" and s.map_tiles == "OpenStreetMap" and not s.prefetch and s.solver == "local"
    assert "tok-123" not in repr(s) and "pw" not in repr(s)
    assert Settings.from_env({"TOURPREF_ADMIN_TOKEN": ""}).admin_token is None  # empty = disabled


@pytest.mark.parametrize("env,named", [({"TOURPREF_MAX_UPLOAD": "big"}, "TOURPREF_MAX_UPLOAD"),
                                       ({"TOURPREF_MAX_UPLOAD": "10"}, "TOURPREF_MAX_UPLOAD"),
                                       ({"TOURPREF_SOLVER": "magic"}, "TOURPREF_SOLVER"),
                                       ({"TOURPREF_PREFETCH": "maybe"}, "TOURPREF_PREFETCH")])
def test_bad_values_name_the_variable(env, named) -> None:
    with pytest.raises(SettingsError, match=named):
        Settings.from_env(env)
