"""What a new user meets in their first hour with the ``lanemap`` command and the server: each
option explained, keys that say where they went, quiet start-up logs, and answers that say
what to do."""

from __future__ import annotations

import argparse
import os
import subprocess

from fastapi.testclient import TestClient

from mapping_service.api.app import create_app
from mapping_service.cli.main import build_parser
from mapping_service.core.settings import Settings
from tests.service.live import LANEMAP


def _actions(parser: argparse.ArgumentParser, path: str = "lanemap"):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _actions(sub, f"{path} {name}")
        elif not isinstance(action, argparse._HelpAction):
            yield path, action


def test_every_option_of_every_command_says_what_it_does():
    silent = [
        f"{path} {action.option_strings or action.dest}"
        for path, action in _actions(build_parser())
        if not action.help
    ]
    assert silent == []


def _run(tmp_path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("LANEMAP_")}
    return subprocess.run(
        [LANEMAP, *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )


def test_a_key_says_where_it_is_kept_and_a_new_data_dir_is_pointed_out(tmp_path):
    first = _run(tmp_path, "keys", "create", "alice")
    assert first.returncode == 0, first.stderr
    assert first.stdout.strip().splitlines()[-1].startswith("lm_")
    data_dir = (tmp_path / "lanemap-data").resolve()
    assert f"there was no LaneMap data in {data_dir}" in first.stderr
    assert f"the key is kept in {data_dir / 'lanemap.sqlite'}" in first.stderr
    second = _run(tmp_path, "keys", "create", "bob")
    assert "there was no LaneMap data" not in second.stderr  # the same data dir, found again
    assert "alembic" not in first.stderr + second.stderr  # no migration chatter


def test_migrations_talk_only_when_asked(tmp_path):
    quiet = _run(tmp_path, "migrate")
    loud = _run(tmp_path, "migrate", "--verbose")
    assert quiet.returncode == loud.returncode == 0
    assert "alembic" not in quiet.stderr and "alembic" in loud.stderr


def test_an_unknown_key_is_told_where_keys_come_from_and_head_is_answered(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, _env_file=None))
    from mapping_service.core.migrations import upgrade

    upgrade(app.state.lanemap.settings.resolved_database_url)
    with TestClient(app) as client:
        r = client.get("/segments", headers={"Authorization": "Bearer lm_nothere_secret"})
        assert r.status_code == 401
        assert "lanemap keys create" in r.json()["message"] and "--data-dir" in r.json()["message"]
        head = client.head("/", follow_redirects=False)
        assert head.status_code == 307 and head.headers["location"] == "/ui/"
