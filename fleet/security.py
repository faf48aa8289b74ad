"""Who a process is on the zenoh network: its credentials, and how they reach it.

With ``security.mode: usrpwd`` (the default) the launcher makes one identity per process per run (the
simulator, each ``controller/<id>``, the recorder, the viewer bridge and the launcher itself) and its
router admits only those identities, each with its own access-control rules (:mod:`fleet.tools.security`).

Credentials never travel on a command line (anyone on the machine can read ``/proc/<pid>/cmdline``):
the launcher writes each identity to a file only its user can read (0600) in a per-run folder only its
user can enter (0700), and names the file in the child's environment as ``FLEET_ZENOH_CREDENTIALS``
(the variable holds a path, never a secret). :class:`fleet.bus.ZenohBus` reads it when it opens the
session. The launcher removes the folder when the run ends.

The file is JSON, ``{"user": "...", "password": "..."}``. A process run by hand against a router that
wants credentials is given the same way: ``FLEET_ZENOH_CREDENTIALS=me.json python -m controller ...``.
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ENV_VAR = "FLEET_ZENOH_CREDENTIALS"


class CredentialsError(Exception):
    """A credentials file that cannot be used: missing, readable by others, or malformed. One line, with the fix."""


@dataclass(frozen=True)
class Credentials:
    """A zenoh usrpwd identity. The password is left out of ``repr`` so it never reaches a log line."""

    user: str
    password: str = field(repr=False)

    def usrpwd(self) -> dict[str, str]:
        """The client's ``transport/auth/usrpwd`` section."""
        return {"user": self.user, "password": self.password}


@dataclass(frozen=True)
class RouterSecurity:
    """What a router needs to admit a run's identities and apply its rules.

    ``dictionary_file`` holds one ``user:password`` line per identity (zenoh's usrpwd dictionary);
    ``access_control`` is the router's ``access_control`` section (rules, subjects, policies).
    """

    dictionary_file: Path
    access_control: dict[str, Any]


def write_private(path: Path, text: str) -> None:
    """Create ``path`` readable and writable by its owner only (0600); it must not exist yet."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)


def save_credentials(creds: Credentials, path: Path) -> None:
    write_private(path, json.dumps({"user": creds.user, "password": creds.password}))


def load_credentials(path: str | Path) -> Credentials:
    """Read a credentials file; it must be a regular file that only its owner can read."""
    p = Path(path)
    try:
        st = p.stat()
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise CredentialsError(
            f"{ENV_VAR}={p}: cannot read it ({exc.strerror}); point it at a credentials file"
        ) from None
    if not stat.S_ISREG(st.st_mode) or st.st_mode & 0o077:
        raise CredentialsError(
            f"{ENV_VAR}={p}: the file is readable by others (mode {stat.S_IMODE(st.st_mode):o}); chmod 600 {p}"
        )
    try:
        data = json.loads(text)
        user, password = data["user"], data["password"]
    except (ValueError, KeyError, TypeError):
        raise CredentialsError(
            f'{ENV_VAR}={p}: not a credentials file; write {{"user": "...", "password": "..."}}'
        ) from None
    if not isinstance(user, str) or not isinstance(password, str) or not user or not password:
        raise CredentialsError(f"{ENV_VAR}={p}: user and password must be non-empty strings")
    return Credentials(user, password)


def credentials_from_env(environ: Mapping[str, str] | None = None) -> Credentials | None:
    """The credentials named by ``FLEET_ZENOH_CREDENTIALS``, or None when it is not set."""
    env = os.environ if environ is None else environ
    path = env.get(ENV_VAR)
    return load_credentials(path) if path else None
