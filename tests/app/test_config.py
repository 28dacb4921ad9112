"""app/config.py: settings from the environment, with clear errors and no secret in their repr."""

from __future__ import annotations

import re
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
    s = Settings.from_env(
        {
            "TOURPREF_DATA_DIR": "/srv/x",
            "TOURPREF_DATABASE_URL": "postgresql+psycopg://u:pw@h/db",
            "TOURPREF_ADMIN_TOKEN": "tok-123",
            "TOURPREF_MAP_TILES": "OpenStreetMap.Mapnik",
            "TOURPREF_PREFETCH": "0",
            "TOURPREF_SOLVER": "local",
        }
    )
    assert s.data_dir == Path("/srv/x") and s.database_url.startswith("postgresql") and not s.is_sqlite
    assert s.admin_token == "tok-123" and s.map_tiles == "OpenStreetMap.Mapnik"
    assert not s.prefetch and s.solver == "local"
    assert "tok-123" not in repr(s) and "pw" not in repr(s)
    assert Settings.from_env({"TOURPREF_ADMIN_TOKEN": ""}).admin_token is None  # empty = disabled


@pytest.mark.parametrize(
    "env,named",
    [
        ({"TOURPREF_MAX_UPLOAD": "big"}, "TOURPREF_MAX_UPLOAD"),
        ({"TOURPREF_MAX_UPLOAD": "10"}, "TOURPREF_MAX_UPLOAD"),
        ({"TOURPREF_SOLVER": "magic"}, "TOURPREF_SOLVER"),
        ({"TOURPREF_PREFETCH": "maybe"}, "TOURPREF_PREFETCH"),
    ],
)
def test_bad_values_name_the_variable(env, named) -> None:
    with pytest.raises(SettingsError, match=named):
        Settings.from_env(env)


def test_host_and_port_have_defaults_and_a_checked_range() -> None:
    s = Settings.from_env({})
    assert (s.host, s.port) == ("127.0.0.1", 8000)
    s = Settings.from_env({"TOURPREF_HOST": "0.0.0.0", "TOURPREF_PORT": "8123"})
    assert (s.host, s.port) == ("0.0.0.0", 8123)
    for bad in ("abc", "0", "65536", "-1", "80.5"):
        with pytest.raises(SettingsError) as exc:
            Settings.from_env({"TOURPREF_PORT": bad})
        assert str(exc.value) == f"TOURPREF_PORT must be an integer in 1..65535, got {bad!r}"


def test_every_bad_variable_gets_one_line_naming_it_and_its_value() -> None:
    with pytest.raises(SettingsError) as exc:
        Settings.from_env(
            {
                "TOURPREF_PORT": "abc",
                "TOURPREF_SOLVER": "magic",
                "TOURPREF_MAX_UPLOAD": "10",
                "TOURPREF_PREFETCH": "maybe",
            }
        )
    lines = str(exc.value).splitlines()
    assert len(lines) == 4
    by_name = {line.split()[0]: line for line in lines}
    assert by_name["TOURPREF_PORT"].endswith("got 'abc'")
    assert (
        by_name["TOURPREF_SOLVER"].startswith("TOURPREF_SOLVER must be one of [")
        and "'local'" in by_name["TOURPREF_SOLVER"]
    )
    assert by_name["TOURPREF_MAX_UPLOAD"] == "TOURPREF_MAX_UPLOAD must be a number of bytes, at least 1000, got '10'"
    assert by_name["TOURPREF_PREFETCH"].endswith("got 'maybe'")


def test_a_database_url_that_does_not_parse_is_refused_without_echoing_it() -> None:
    with pytest.raises(SettingsError, match="TOURPREF_DATABASE_URL") as exc:
        Settings.from_env({"TOURPREF_DATABASE_URL": "not a url:secret-pw-91"})
    assert "secret-pw-91" not in str(exc.value)


def test_repr_and_str_hide_the_admin_token_and_the_database_password() -> None:
    s = Settings.from_env(
        {
            "TOURPREF_ADMIN_TOKEN": "tok-secret-4410",
            "TOURPREF_DATABASE_URL": "postgresql+psycopg://alice:pw-secret-8817@db.example/tourpref",
        }
    )
    for text in (repr(s), str(s), f"{s}", f"{s!r}"):
        assert "tok-secret-4410" not in text and "pw-secret-8817" not in text
        assert "admin_token=set" in text and "postgresql+psycopg://alice:***@db.example/tourpref" in text
    assert "admin_token=unset" in repr(Settings.from_env({}))


def test_prefetch_spellings_and_tiles_none() -> None:
    for raw, want in (("0", False), ("off", False), ("No", False), (" 1 ", True), ("true", True), ("on", True)):
        assert Settings.from_env({"TOURPREF_PREFETCH": raw}).prefetch is want
    assert Settings.from_env({"TOURPREF_MAP_TILES": "None"}).map_tiles is None
    assert Settings.from_env({"TOURPREF_MAP_TILES": "Esri.WorldImagery"}).map_tiles == "Esri.WorldImagery"


def test_unknown_tile_providers_stop_the_start_naming_the_variable() -> None:
    unknown = "TOURPREF_MAP_TILES must be an xyzservices tile provider name .*got 'Atlantis.Tiles'"
    with pytest.raises(SettingsError, match=unknown):
        Settings.from_env({"TOURPREF_MAP_TILES": "Atlantis.Tiles"})
    with pytest.raises(SettingsError, match="TOURPREF_MAP_TILES must be a tile provider that needs no API key"):
        Settings.from_env({"TOURPREF_MAP_TILES": "Thunderforest.OpenCycleMap"})


def test_keyword_settings_never_read_the_environment(tmp_path, monkeypatch) -> None:
    """Tests build Settings by keyword: what the shell exports must not change them; from_env() reads it."""
    monkeypatch.setenv("TOURPREF_PORT", "8765")
    monkeypatch.setenv("TOURPREF_DATABASE_URL", "postgresql+psycopg://u:p@h/db")
    s = Settings(data_dir=tmp_path, max_upload_bytes=5000, prefetch=False)
    assert s.port == 8000 and s.database_url == f"sqlite:///{tmp_path / 'tourpref.sqlite3'}"
    assert s.max_upload_bytes == 5000 and not s.prefetch
    assert Settings.from_env().port == 8765 and not Settings.from_env().is_sqlite
    with pytest.raises(ValueError):
        Settings(data_dri=tmp_path)  # a misspelt keyword is an error, not a default
    with pytest.raises(ValueError):
        s.port = 9000  # frozen


def test_fixed_caps_are_not_environment_settings() -> None:
    s = Settings.from_env({"TOURPREF_MAX_REGIONS": "3", "TOURPREF_MAX_ROBOTS": "1000"})
    assert s.max_regions == 500 and s.max_robots == 8
    assert Settings(data_dir=Path("/srv/x"), max_regions=3).max_regions == 3  # tests may still lower them


def test_rate_limits_parse_with_limits_and_off_disables() -> None:
    s = Settings.from_env({})
    assert (s.rate_sessions.amount, s.rate_sessions.get_expiry()) == (120, 60)
    assert (s.rate_scenarios.amount, s.rate_scenarios.get_expiry()) == (60, 60)
    s = Settings.from_env({"TOURPREF_RATE_SESSIONS": "3/minute", "TOURPREF_RATE_SCENARIOS": "10 per 5 seconds"})
    assert (s.rate_sessions.amount, s.rate_sessions.get_expiry()) == (3, 60)
    assert (s.rate_scenarios.amount, s.rate_scenarios.get_expiry()) == (10, 5)
    assert "rate_sessions='3 per minute'" in repr(s) and "rate_scenarios='10 per 5 seconds'" in repr(s)
    for off in ("0", "off", "OFF", "none"):
        assert Settings.from_env({"TOURPREF_RATE_SESSIONS": off}).rate_sessions is None
    assert Settings(data_dir=Path("/srv/x"), rate_scenarios="off", rate_sessions="2/hour").rate_sessions.amount == 2


@pytest.mark.parametrize("bad", ["lots", "0/minute", "-1/minute", "3/fortnight", "1/second;100/minute", "3 / "])
def test_a_bad_rate_names_the_variable_and_the_value(bad: str) -> None:
    with pytest.raises(SettingsError) as exc:
        Settings.from_env({"TOURPREF_RATE_SCENARIOS": bad})
    assert str(exc.value) == (
        f"TOURPREF_RATE_SCENARIOS must be a rate such as 120/minute or 10 per second (0 or off: no limit), got {bad!r}"
    )


def test_every_environment_setting_is_documented() -> None:
    from app.config import NOT_FROM_ENV, ROOT, env_name

    documented = set(re.findall(r"`(TOURPREF_[A-Z_]+)`", (ROOT / "docs" / "app.md").read_text()))
    names = {env_name(f) for f in Settings.model_fields if f not in NOT_FROM_ENV}
    assert names <= documented, names - documented
