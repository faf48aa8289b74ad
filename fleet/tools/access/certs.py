"""``fleet certs DIR``: a development CA and one key and certificate per identity of a run, for mTLS.

A fleet spread over several machines talks to one router over TLS with mutual authentication
(``fleet run --listen tls/ADDR:PORT --certs DIR``, ``fleet join ... --certs DIR``). Each process presents
the certificate of its identity; the router admits only certificates signed by the run's CA and applies
the access control of :mod:`fleet.tools.access.security` to the certificate's common name.

The folder holds, each 0600 in a 0700 folder:

- ``ca.pem`` (the CA certificate every process checks the other side against) and ``ca.key`` (its key:
  it stays on the machine that made the folder, no process reads it);
- ``router.pem`` / ``router.key``: the router's, for the names it is reached by (``localhost``,
  ``127.0.0.1``, this machine's host name and every ``--host``);
- ``<role>-<id>.pem`` / ``.key`` per process name of :func:`fleet.tools.access.names.identities`, common name
  :func:`common_name` (``controller/r1`` -> ``controller-r1``).

A site with its own CA writes the same file names itself. Certificates are made with the
``cryptography`` package (the ``tools`` extra; no ``openssl`` command needed): EC P-256 keys (PKCS#8
PEM), X.509 v3 signed with SHA-256, with the extensions rustls checks: the CA's basic constraints
(critical, CA) and key usage (critical, keyCertSign and cRLSign); each leaf's basic constraints
(critical, not a CA), key usage (critical, digitalSignature and keyEncipherment), extended key usage
serverAuth and clientAuth, and subject alternative names (the router's addresses and names, a process's
common name); key identifiers on both (:mod:`fleet.tools.access.ca`).
"""

from __future__ import annotations

import socket
import stat
from collections.abc import Iterable, Sequence
from pathlib import Path

from fleet.tools.access.names import ROUTER, common_name, files_of, identities


class CertsError(Exception):
    """A certificates folder that cannot be made or used. One line, with the fix."""


def check_folder(folder: str | Path, processes: Iterable[str], flag: str = "--certs") -> Path:
    """The folder resolved, once ``ca.pem`` and the certificate and key of each of ``processes`` are there
    and the folder and the keys are private; else :class:`CertsError` naming the first missing file."""
    p = Path(folder).expanduser().resolve()
    if not p.is_dir():
        raise CertsError(
            f"{flag} {folder}: no such folder; make one with fleet certs {folder} --config CONFIG"
        )
    if stat.S_IMODE(p.stat().st_mode) & 0o077:
        raise CertsError(f"{flag} {folder}: the folder is open to others; chmod 700 {folder}")
    need = [p / "ca.pem"]
    for name in processes:
        need.extend(files_of(p, name))
    for path in need:
        if not path.is_file():
            raise CertsError(
                f"{flag} {folder}: {path.name} is missing; make the folder with fleet certs {folder} --config "
                "CONFIG (or copy it from the machine that made it)"
            )
        if path.suffix == ".key" and stat.S_IMODE(path.stat().st_mode) & 0o077:
            raise CertsError(f"{flag} {folder}: {path.name} is readable by others; chmod 600 {path}")
    return p


def make_certs(folder: str | Path, processes: Sequence[str], hosts: Sequence[str] = ()) -> list[Path]:
    """Write a development CA and a key and certificate for the router and each of ``processes``.

    ``folder`` must not exist or be empty; it is made 0700, every file 0600. Returns the files written."""
    from fleet.tools.access.ca import write_ca_and_leaves  # cryptography: only when certificates are made

    out = Path(folder).expanduser()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CertsError(f"fleet certs {folder}: exists and is not an empty folder; give a new folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        out.chmod(0o700)
    except OSError as exc:
        raise CertsError(f"fleet certs {folder}: cannot make the folder ({exc.strerror})") from None
    leaves = [
        (name, files_of(out, name), ["localhost", "127.0.0.1", socket.gethostname(), *hosts])
        if name == ROUTER
        else (name, files_of(out, name), [common_name(name)])
        for name in [ROUTER, *processes]
    ]
    return write_ca_and_leaves(out / "ca.pem", out / "ca.key", [(common_name(n), f, h) for n, f, h in leaves])


def certs_command(
    folder: str, config: str | None, robots: str | None, hosts: Sequence[str], viewer: bool
) -> int:
    """The body of ``fleet certs``: returns the exit code."""
    import sys

    from fleet.config import ConfigError, load_config
    from fleet.proc import EXIT_CONFIG, EXIT_OK
    from fleet.tools.access.ca import DAYS as CA_DAYS

    if config is not None:
        try:
            ids = list(load_config(config).robot_ids)
        except ConfigError as exc:
            print(exc, file=sys.stderr)
            return EXIT_CONFIG
    elif robots:
        ids = [r for r in robots.split(",") if r]
    else:
        print(
            "fleet certs: give --config CONFIG or --robots r1,r2 (whose identities to certify)",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    try:
        files = make_certs(
            folder, identities(ids, bridge=viewer, foxglove=viewer, ros=viewer), hosts
        )  # the viewing taps
    except CertsError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    print(
        f"wrote {len(files)} files to {Path(folder).resolve()} (a development CA valid {CA_DAYS} days; "
        "copy the folder without ca.key to the machines that join)"
    )
    return EXIT_OK
