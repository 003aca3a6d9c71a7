"""Service settings: environment variables, or a JSON / TOML file named by ``GATEWAY_CONFIG``
(or ``gateway serve --config FILE``); the environment wins over the file, command-line
options over both.

=============================  ====================================  =======================
variable                       meaning                               default
=============================  ====================================  =======================
``GATEWAY_DB_URL``             database URL (SQLite or PostgreSQL)   SQLite under home
``GATEWAY_HOME``               data folder (SQLite file, files)      ~/.local/share/...
``GATEWAY_HOST``               listen address                        127.0.0.1
``GATEWAY_PORT``               listen port                           8586
``GATEWAY_INBOX``              inbox folder to watch (unset: off)    -
``GATEWAY_INBOX_POLL_S``       inbox polling interval                1.0
``GATEWAY_MAX_BODY_BYTES``     largest request body                  16 MiB
``GATEWAY_JOB_WORKERS``        background job threads                2
``GATEWAY_ALLOW_SELF_APPROVAL`` approver may approve own plan        false
``GATEWAY_STRICT_INGEST``      ingest in strict mode                 false
``GATEWAY_APPROVAL_KEY_FILE``  approval-seal key (32 bytes, 0600)    $GATEWAY_HOME/approval.key
``GATEWAY_NATS_URL``           NATS server of the event feed         - (events wait)
``GATEWAY_NATS_STREAM``        JetStream stream of the feed          GATEWAY
``GATEWAY_NATS_PREFIX``        first token of the feed's subjects    gateway
``GATEWAY_EVENTS_RELAY``       run the outbox relay here             true
``GATEWAY_SESSION_TTL_S``      console session lifetime, s           28800 (8 h)
``GATEWAY_SESSION_IDLE_S``     console session idle timeout, s       1800 (30 min)
``GATEWAY_CONSOLE_TILE_URL``   tile URL template of the console map  - (shipped basemap)
``GATEWAY_CONSOLE_STYLE_URL``  MapLibre style URL of the console     - (shipped basemap)
=============================  ====================================  =======================
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from gateway.errors import ValidationError

_TRUE = {"1", "true", "yes", "on"}


@dataclass(slots=True)
class Settings:
    db_url: str | None = None
    home: Path | None = None
    host: str = "127.0.0.1"
    port: int = 8586
    inbox: Path | None = None
    inbox_poll_s: float = 1.0
    max_body_bytes: int = 16 * 1024 * 1024
    job_workers: int = 2
    allow_self_approval: bool = False
    strict_ingest: bool = False
    approval_key_file: Path | None = None
    #: terrain folder (DTED / GeoTIFF, docs/terrain.md): plan checks add the terrain clearance
    terrain_dir: Path | None = None
    terrain_clearance_m: float = 150.0
    nats_url: str | None = None
    nats_stream: str = "GATEWAY"
    nats_prefix: str = "gateway"
    events_relay: bool = True
    #: console sessions (gateway/app/sessions.py): absolute lifetime and idle timeout, seconds
    session_ttl_s: float = 8 * 3600.0
    session_idle_s: float = 1800.0
    #: the console's map: a tile URL template (``https://tiles.example/{z}/{x}/{y}.png``) or a
    #: MapLibre style URL of a site's tile server; unset, the shipped Natural Earth basemap
    console_tile_url: str | None = None
    console_style_url: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def data_dir(self) -> Path:
        from gateway.store.schema import gateway_home

        return Path(self.home) if self.home else gateway_home() / "service"

    @property
    def approval_key_path(self) -> Path:
        """``approval_key_file``, else ``approval.key`` in the home (``$GATEWAY_HOME``)."""
        from gateway.app.seal import key_path

        if self.approval_key_file:
            return Path(self.approval_key_file)
        return key_path(None, home=Path(self.home) if self.home else None)

    @property
    def url(self) -> str:
        from gateway.store.schema import default_db_url

        if self.db_url:
            return self.db_url
        if self.home:
            return f"sqlite:///{Path(self.home) / 'gateway.db'}"
        return default_db_url()

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None, **overrides: Any) -> Settings:
        """File (``path`` or ``$GATEWAY_CONFIG``), then environment, then ``overrides``."""
        s = cls()
        path = path or os.environ.get("GATEWAY_CONFIG")
        if path:
            s = s.updated(_read_file(Path(path)))
        env: dict[str, Any] = {}
        for f in fields(cls):
            if f.name == "extra":
                continue
            v = os.environ.get("GATEWAY_" + f.name.upper())
            if v not in (None, ""):
                env[f.name] = v
        if os.environ.get("GATEWAY_INBOX"):
            env["inbox"] = os.environ["GATEWAY_INBOX"]
        s = s.updated(env)
        return s.updated({k: v for k, v in overrides.items() if v is not None})

    def updated(self, values: dict[str, Any]) -> Settings:
        known = {f.name: f for f in fields(self)}
        conv: dict[str, Any] = {}
        for k, v in values.items():
            if k not in known or k == "extra":
                raise ValidationError(
                    f"unknown setting {k!r}",
                    field=k,
                    expected="|".join(n for n in known if n != "extra"),
                )
            conv[k] = _convert(k, v)
        return replace(self, **conv)


def _convert(name: str, v: Any) -> Any:
    try:
        if name in ("port", "max_body_bytes", "job_workers"):
            n = int(v)
            if n < (0 if name == "port" else 1):
                raise ValueError
            return n
        if name in ("session_ttl_s", "session_idle_s"):
            x = float(v)
            if not 10 <= x <= 30 * 86400:
                raise ValueError
            return x
        if name in ("console_tile_url", "console_style_url"):
            if v is None or str(v).strip() == "":
                return None
            u = str(v).strip()
            if (
                not u.startswith(("https://", "http://"))
                or len(u) > 2000
                or any(ch in u for ch in " \"'\\;\r\n")
            ):
                raise ValueError
            return u
        if name in ("inbox_poll_s", "terrain_clearance_m"):
            x = float(v)
            if not x > 0:
                raise ValueError
            return x
        if name == "nats_url" and v:
            u = str(v).strip()
            if not u.startswith(("nats://", "tls://", "ws://", "wss://")):
                raise ValueError
            return u
        if name in ("nats_stream", "nats_prefix"):
            t = str(v).strip()
            if not t or any(ch in t for ch in " .*>\t") or len(t) > 64:
                raise ValueError
            return t
        if name in ("allow_self_approval", "strict_ingest", "events_relay"):
            return v if isinstance(v, bool) else str(v).strip().lower() in _TRUE
        if name in ("home", "inbox", "approval_key_file", "terrain_dir"):
            return Path(v) if v else None
        return str(v) if v is not None else None
    except (TypeError, ValueError):
        raise ValidationError(f"bad value for setting {name}: {v!r}", field=name, got=v) from None


def _read_file(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValidationError(f"cannot read settings file: {exc}", source=str(path)) from None
    try:
        if path.suffix.lower() == ".toml":
            import tomllib

            data = tomllib.loads(text)
            data = data.get("gateway", data)
        else:
            data = json.loads(text)
    except (ValueError, TypeError) as exc:
        raise ValidationError(f"bad settings file: {exc}", source=str(path)) from None
    if not isinstance(data, dict):
        raise ValidationError("settings file must hold an object", source=str(path))
    return data
