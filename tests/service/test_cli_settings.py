"""`gateway users` / `gateway consumers` verbs and the service settings."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gateway.errors import ValidationError
from gateway.service.settings import Settings


def test_users_add_prints_token_once_and_revoke(tmp_path: Path, capsys) -> None:
    from gateway.app.users import authenticate
    from gateway.cli import main
    from gateway.store import open_database

    url = f"sqlite:///{tmp_path / 'g.db'}"
    assert main(["--db", url, "users", "add", "alice", "--role", "approver", "--by", "t"]) == 0
    token = capsys.readouterr().out.strip()
    assert token.startswith("gw_") and len(token) > 40
    eng = open_database(url)
    assert authenticate(eng, token).role == "approver"  # type: ignore[union-attr]
    assert main(["--db", url, "users", "add", "alice", "--role", "viewer"]) == 1
    capsys.readouterr()
    assert main(["--db", url, "users", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed[0]["name"] == "alice" and token not in json.dumps(listed)
    assert main(["--db", url, "users", "revoke", "alice"]) == 0
    assert authenticate(eng, token) is None
    with pytest.raises(SystemExit) as bad_role:  # argparse: usage error
        main(["--db", url, "users", "add", "bob", "--role", "root"])
    assert bad_role.value.code == 2
    capsys.readouterr()
    assert (
        main(
            [
                "--db",
                url,
                "consumers",
                "add",
                "c2",
                "--clearance",
                "NATO SECRET",
                "--rel",
                "gbr,usa",
            ]
        )
        == 0
    )
    assert main(["--db", url, "consumers", "add", "c3", "--clearance", "SUPER"]) == 1
    capsys.readouterr()
    assert main(["--db", url, "consumers", "list", "--json"]) == 0
    cs = json.loads(capsys.readouterr().out)
    assert cs == [{**cs[0], "name": "c2", "clearance": "SECRET", "releasability": ["GBR", "USA"]}]
    eng.dispose()


def test_settings_file_env_and_overrides(tmp_path: Path, monkeypatch) -> None:
    f = tmp_path / "gw.toml"
    f.write_text('[gateway]\nport = 9001\nmax_body_bytes = 1000\ninbox = "/srv/in"\n')
    monkeypatch.setenv("GATEWAY_PORT", "9002")
    monkeypatch.delenv("GATEWAY_INBOX", raising=False)
    s = Settings.load(f)
    assert s.port == 9002 and s.max_body_bytes == 1000 and s.inbox == Path("/srv/in")
    assert Settings.load(f, port=9003).port == 9003
    j = tmp_path / "gw.json"
    j.write_text(json.dumps({"allow_self_approval": "yes", "job_workers": 3}))
    monkeypatch.delenv("GATEWAY_PORT")
    s = Settings.load(j)
    assert s.allow_self_approval is True and s.job_workers == 3 and s.port == 8586
    j.write_text(json.dumps({"prot": 1}))
    with pytest.raises(ValidationError, match="unknown setting 'prot'"):
        Settings.load(j)
    j.write_text(json.dumps({"port": "eighty"}))
    with pytest.raises(ValidationError, match="port"):
        Settings.load(j)
    monkeypatch.setenv("GATEWAY_INBOX_POLL_S", "-1")
    with pytest.raises(ValidationError, match="inbox_poll_s"):
        Settings.load()
