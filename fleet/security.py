"""Who a process is on the zenoh network: its credentials, and how they reach it.

With ``security.mode: usrpwd`` (the default) the launcher makes one identity per process per run (the
simulator, each ``controller/<id>``, the recorder, the viewer bridge and the launcher itself) and its
router admits only those identities, each with its own access-control rules (:mod:`fleet.tools.access.security`).

Credentials never travel on a command line (anyone on the machine can read ``/proc/<pid>/cmdline``):
the launcher writes each identity to a file only its user can read (0600) in a per-run folder only its
user can enter (0700), and names the file in the child's environment as ``FLEET_ZENOH_CREDENTIALS``
(the variable holds a path, never a secret). :class:`fleet.bus.ZenohBus` reads it when it opens the
session. The launcher removes the folder when the run ends.

The file is JSON, ``{"user": "...", "password": "..."}``. A process run by hand against a router that
wants credentials is given the same way: ``FLEET_ZENOH_CREDENTIALS=me.json python -m controller ...``.

Over mutual TLS (``fleet run --listen tls/...``, :mod:`fleet.tools.access.certs`) the identity is the
certificate's common name instead of a user name and password, and the file names the files instead:
``{"user": "controller/r1", "tls": {"root_ca_certificate": PATH, "certificate": PATH, "private_key":
PATH}}`` (paths; the private key stays in its own 0600 file).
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
class TlsFiles:
    """The files of one side of a mutual-TLS link: the CA it checks the other side against, and its own
    certificate and private key (PEM)."""

    root_ca_certificate: Path
    certificate: Path
    private_key: Path

    def as_json(self) -> dict[str, str]:
        return {
            "root_ca_certificate": str(self.root_ca_certificate),
            "certificate": str(self.certificate),
            "private_key": str(self.private_key),
        }


@dataclass(frozen=True)
class Credentials:
    """A zenoh identity: usrpwd (``password``) or a TLS client certificate (``tls``), or both.

    The password is left out of ``repr`` so it never reaches a log line."""

    user: str
    password: str | None = field(default=None, repr=False)
    tls: TlsFiles | None = None

    def usrpwd(self) -> dict[str, str]:
        """The client's ``transport/auth/usrpwd`` section."""
        return {"user": self.user, "password": self.password or ""}


@dataclass(frozen=True)
class RouterSecurity:
    """What a router needs to admit a run's identities and apply its rules.

    ``dictionary_file`` holds one ``user:password`` line per identity (zenoh's usrpwd dictionary; None
    under mutual TLS, where the certificate is the identity); ``access_control`` is the router's
    ``access_control`` section (rules, subjects, policies; None: no rules).
    """

    dictionary_file: Path | None
    access_control: dict[str, Any] | None
    tls: TlsFiles | None = None  # mutual TLS: the router's CA, certificate and key


def write_private(path: Path, text: str) -> None:
    """Create ``path`` readable and writable by its owner only (0600); it must not exist yet."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)


def save_credentials(creds: Credentials, path: Path) -> None:
    data: dict[str, Any] = {"user": creds.user}
    if creds.password is not None:
        data["password"] = creds.password
    if creds.tls is not None:
        data["tls"] = creds.tls.as_json()
    write_private(path, json.dumps(data))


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
    bad = f'{ENV_VAR}={p}: not a credentials file; write {{"user": "...", "password": "..."}}'
    try:
        data = json.loads(text)
        user, password, tls = data["user"], data.get("password"), data.get("tls")
    except (ValueError, KeyError, TypeError, AttributeError):
        raise CredentialsError(bad) from None
    if tls is None and password is None:
        raise CredentialsError(bad)
    if (
        not isinstance(user, str)
        or not user
        or (password is not None and (not isinstance(password, str) or not password))
    ):
        raise CredentialsError(f"{ENV_VAR}={p}: user and password must be non-empty strings")
    files = None
    if tls is not None:
        try:
            files = TlsFiles(*(Path(tls[k]) for k in ("root_ca_certificate", "certificate", "private_key")))
        except (KeyError, TypeError):
            raise CredentialsError(
                f"{ENV_VAR}={p}: tls must name root_ca_certificate, certificate and private_key"
            ) from None
        for f in (files.root_ca_certificate, files.certificate, files.private_key):
            if not f.is_file():
                raise CredentialsError(f"{ENV_VAR}={p}: {f} is missing; point tls at existing PEM files")
    return Credentials(user, password, files)


def credentials_from_env(environ: Mapping[str, str] | None = None) -> Credentials | None:
    """The credentials named by ``FLEET_ZENOH_CREDENTIALS``, or None when it is not set."""
    env = os.environ if environ is None else environ
    path = env.get(ENV_VAR)
    return load_credentials(path) if path else None
