"""docker-compose.yml and the Dockerfile: the documented settings, the SQLite file on a volume."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def test_compose_runs_the_app_with_sqlite_on_a_volume() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    svc = compose["services"]["tourpref"]
    env = svc["environment"]
    data_dir = env["TOURPREF_DATA_DIR"]
    assert env["TOURPREF_DATABASE_URL"] == f"sqlite:///{data_dir}/tourpref.sqlite3"
    mounts = {v.split(":")[1]: v.split(":")[0] for v in svc["volumes"]}
    assert mounts[data_dir] in compose["volumes"]  # a named volume, not the image's filesystem
    documented = set(re.findall(r"`(TOURPREF_[A-Z_]+)`", (ROOT / "docs" / "app.md").read_text()))
    assert set(env) <= documented
    readme = ROOT / "README.md"
    if readme.is_file():
        assert set(env) <= set(re.findall(r"`(TOURPREF_[A-Z_]+)`", readme.read_text()))
    # core reads the shared data as <repo>/../shared/data: the mount must land there inside the image
    workdir = re.search(r"^WORKDIR (\S+)", (ROOT / "Dockerfile").read_text(), re.M).group(1)
    assert mounts.get(str(Path(workdir).parent / "shared" / "data")) == "../shared/data"


def test_dockerfile_serves_on_all_interfaces() -> None:
    text = (ROOT / "Dockerfile").read_text()
    assert 'CMD ["tourpref", "serve", "--host", "0.0.0.0"' in text
    assert "ENV TOURPREF_DATA_DIR=/data" in text
