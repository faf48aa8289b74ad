"""Who a process is on the zenoh network: its credentials, and how they reach it.

With ``security.mode: usrpwd`` (the default) the launcher makes one identity per process per run (the
simulator, each ``controller/<id>``, the recorder, the viewer bridge and the launcher itself) and its
router admits only those identities, each with its own access-control rules (:mod:`fleet.tools.access.security`).

Credentials never travel on a command line (anyone on the machine can read ``/proc/<pid>/cmdline``)
and, from the launcher, never through a file: every child runs as the same user, so a file one child
can read, all can. The launcher hands each child its own identity through an **inherited pipe**: it
writes the JSON into a fresh pipe, closes the writing end, passes the reading end to that child alone
(``pass_fds``) and names it in the child's environment as ``FLEET_ZENOH_CREDENTIALS=fd:<n>``; the
child reads it to the end once, closes it (its number then holds /dev/null, so nothing reuses it) and
forgets the variable (:func:`credentials_from_env`), so nothing of the secret is left to read anywhere
but in that process's memory. A pooled process (one process, many trials) gets each trial's identity
on its trial line instead, over the stdin pipe only the launcher writes (:func:`hand_over`). The router's user list stays in the launcher: its dictionary
file lives only while the router opens and is deleted at once.

The JSON is ``{"user": "...", "password": "..."}``. A process run by hand against a router that wants
credentials is given a file (0600) instead: ``FLEET_ZENOH_CREDENTIALS=me.json python -m controller ...``.

Over mutual TLS (``fleet run --listen tls/...``, :mod:`fleet.tools.access.certs`) the identity is the
certificate's common name instead of a user name and password, and the file names the files instead:
``{"user": "controller/r1", "tls": {"root_ca_certificate": PATH, "certificate": PATH, "private_key":
PATH}}`` (paths; the private key stays in its own 0600 file).
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ENV_VAR = "FLEET_ZENOH_CREDENTIALS"
FD_PREFIX = "fd:"  # FLEET_ZENOH_CREDENTIALS=fd:<n>: the identity is on inherited descriptor n
_handed: list[Credentials] = []  # the current trial's identity of a pooled process (hand_over)
_read_from_fd: dict[str, Credentials] = {}  # what an fd:<n> held, read once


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


def credentials_json(creds: Credentials) -> str:
    """The identity as the JSON a credentials file, a pipe or a trial line carries."""
    data: dict[str, Any] = {"user": creds.user}
    if creds.password is not None:
        data["password"] = creds.password
    if creds.tls is not None:
        data["tls"] = creds.tls.as_json()
    return json.dumps(data)


def save_credentials(creds: Credentials, path: Path) -> None:
    write_private(path, credentials_json(creds))


def pipe_with(text: str) -> int:
    """A pipe holding ``text`` with its writing end closed: the reading end, for one child's
    ``pass_fds`` (the caller closes it once the child has started). The text must fit the pipe's
    buffer (64 KiB on Linux; an identity is about 100 bytes)."""
    read_fd, write_fd = os.pipe()
    try:
        os.write(write_fd, text.encode())
    finally:
        os.close(write_fd)
    return read_fd


def hand_over(creds: Credentials | None) -> None:
    """A pooled process's identity for the trial it runs now (None: the trial is over)."""
    _handed.clear()
    if creds is not None:
        _handed.append(creds)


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
    return parse_credentials(text, f"{ENV_VAR}={p}")


def read_credentials_fd(value: str) -> Credentials:
    """The identity on the inherited descriptor ``fd:<n>`` names: read to the end once and closed; a
    second call in the same process gets the same identity back."""
    if value in _read_from_fd:
        return _read_from_fd[value]
    where = f"{ENV_VAR}={value}"
    try:
        fd = int(value[len(FD_PREFIX) :])
        chunks = []
        while chunk := os.read(fd, 65536):
            chunks.append(chunk)
        # the pipe closed, its number held by /dev/null: nothing reuses it for a file that a look at
        # /proc/<pid>/fd/<n> could take for the identity still waiting there
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, fd)
        os.close(devnull)
    except (ValueError, OSError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not a descriptor number"
        raise CredentialsError(
            f"{where}: cannot read it ({why}); the launcher hands it over, or name a file"
        ) from None
    creds = _read_from_fd[value] = parse_credentials(b"".join(chunks).decode("utf-8", "replace"), where)
    return creds


def parse_credentials(text: str, where: str) -> Credentials:
    """An identity from its JSON; ``where`` names its origin in the one-line error."""
    p = where.partition("=")[2] or where
    bad = f'{where}: not a credentials file; write {{"user": "...", "password": "..."}}'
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
        raise CredentialsError(f"{where}: user and password must be non-empty strings")
    files = None
    if tls is not None:
        try:
            files = TlsFiles(*(Path(tls[k]) for k in ("root_ca_certificate", "certificate", "private_key")))
        except (KeyError, TypeError):
            raise CredentialsError(
                f"{where}: tls must name root_ca_certificate, certificate and private_key"
            ) from None
        for f in (files.root_ca_certificate, files.certificate, files.private_key):
            if not f.is_file():
                raise CredentialsError(f"{where}: {f} is missing; point tls at existing PEM files ({p})")
    return Credentials(user, password, files)


def claim_handed() -> None:
    """Read an identity handed over on a descriptor now, as a process's first act (its entry module
    calls this before any other import), so the pipe is empty as early as it can be; a failure is
    said again, in one line, when the bus opens."""
    if os.environ.get(ENV_VAR, "").startswith(FD_PREFIX):
        with contextlib.suppress(CredentialsError):
            credentials_from_env()


def credentials_from_env(environ: Mapping[str, str] | None = None) -> Credentials | None:
    """This process's identity: the one handed over for the current trial (:func:`hand_over`), else
    the one ``FLEET_ZENOH_CREDENTIALS`` names (``fd:<n>``, read once, then the variable is dropped
    from this process's environment so no child of it inherits the name; or a file), else None."""
    if environ is None and _handed:
        return _handed[0]
    env = os.environ if environ is None else environ
    value = env.get(ENV_VAR)
    if not value:
        return None
    if value.startswith(FD_PREFIX):
        creds = read_credentials_fd(value)
        if environ is None:
            os.environ.pop(ENV_VAR, None)
            _handed.append(creds)
        return creds
    return load_credentials(value)
