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

A site with its own CA writes the same file names itself. Certificates are made with the ``openssl``
command (EC P-256 keys, X.509 v3 with the extensions rustls checks: CA basic constraints and key usage;
leaves with serverAuth and clientAuth, and subject alternative names on the router's).
"""

from __future__ import annotations

import ipaddress
import shutil
import socket
import stat
import subprocess
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from fleet.tools.access.names import ROUTER, common_name, files_of, identities

DAYS = 30  # a development CA: short-lived on purpose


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


def _openssl(*args: str) -> None:
    exe = shutil.which("openssl")
    if exe is None:
        raise CertsError(
            "fleet certs: the openssl command is not installed; install it (apt-get install openssl)"
        )
    proc = subprocess.run([exe, *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["failed"])[-1]
        raise CertsError(f"fleet certs: openssl {args[0]}: {last}")


def _key(path: Path) -> None:
    _openssl("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", str(path))
    path.chmod(0o600)


def _sans(hosts: Iterable[str]) -> str:
    out = []
    for h in dict.fromkeys(hosts):
        try:
            ipaddress.ip_address(h)
            out.append(f"IP:{h}")
        except ValueError:
            out.append(f"DNS:{h}")
    return ",".join(out)


def make_certs(folder: str | Path, processes: Sequence[str], hosts: Sequence[str] = ()) -> list[Path]:
    """Write a development CA and a key and certificate for the router and each of ``processes``.

    ``folder`` must not exist or be empty; it is made 0700, every file 0600. Returns the files written."""
    out = Path(folder).expanduser()
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CertsError(f"fleet certs {folder}: exists and is not an empty folder; give a new folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        out.chmod(0o700)
    except OSError as exc:
        raise CertsError(f"fleet certs {folder}: cannot make the folder ({exc.strerror})") from None
    written: list[Path] = []
    ca_pem, ca_key = out / "ca.pem", out / "ca.key"
    with tempfile.TemporaryDirectory(prefix="fleet-certs-") as tmp:
        ca_ext = Path(tmp) / "ca.ext"
        ca_ext.write_text(
            "[req]\ndistinguished_name=dn\nx509_extensions=v3\n[dn]\n"
            "[v3]\nbasicConstraints=critical,CA:TRUE\nkeyUsage=critical,keyCertSign,cRLSign\n"
            "subjectKeyIdentifier=hash\n"
        )
        _key(ca_key)
        _openssl(
            "req", "-new", "-x509", "-key", str(ca_key), "-out", str(ca_pem), "-days", str(DAYS),
            "-subj", "/CN=searchfleet development CA", "-config", str(ca_ext),
        )  # fmt: skip
        written += [ca_pem, ca_key]
        router_hosts = ["localhost", "127.0.0.1", socket.gethostname(), *hosts]
        for name in [ROUTER, *processes]:
            pem, key = files_of(out, name)
            csr, ext = Path(tmp) / "req.csr", Path(tmp) / "leaf.ext"
            lines = [
                "basicConstraints=critical,CA:FALSE",
                "keyUsage=critical,digitalSignature,keyEncipherment",
                "extendedKeyUsage=serverAuth,clientAuth",
                f"subjectAltName={_sans(router_hosts if name == ROUTER else [common_name(name)])}",
            ]
            ext.write_text("\n".join(lines) + "\n")
            _key(key)
            _openssl("req", "-new", "-key", str(key), "-out", str(csr), "-subj", f"/CN={common_name(name)}")
            _openssl(
                "x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey", str(ca_key),
                "-CAcreateserial", "-out", str(pem), "-days", str(DAYS), "-extfile", str(ext),
            )  # fmt: skip
            written += [pem, key]
    for path in out.iterdir():
        if path.suffix == ".srl":
            path.unlink()
        else:
            path.chmod(0o600)
    return written


def certs_command(
    folder: str, config: str | None, robots: str | None, hosts: Sequence[str], viewer: bool
) -> int:
    """The body of ``fleet certs``: returns the exit code."""
    import sys

    from fleet.config import ConfigError, load_config
    from fleet.proc import EXIT_CONFIG, EXIT_OK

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
        files = make_certs(folder, identities(ids, bridge=viewer, foxglove=viewer), hosts)  # the viewing taps
    except CertsError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    print(
        f"wrote {len(files)} files to {Path(folder).resolve()} (a development CA valid {DAYS} days; "
        "copy the folder without ca.key to the machines that join)"
    )
    return EXIT_OK
