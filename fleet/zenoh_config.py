"""How a zenoh session of the fleet is configured: the router's and a client's settings, the link
lease, mutual TLS, and the endpoint helpers the bus and the launcher share.

:func:`router_config` and :func:`client_config` are the only places zenoh is configured
(:mod:`fleet.bus` opens the sessions): no scouting (processes are clients of one router, never peers,
docs/architecture.md "Processes"), a link lease of :data:`LEASE_MS` so a dead process is noticed within
about a second, usrpwd or mutual TLS from :mod:`fleet.security`, and a site's own JSON5 settings
under the fleet's.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

from fleet.security import Credentials, RouterSecurity, TlsFiles

LEASE_MS = 1000  # link lease: a dead process is noticed within about a second
KEEP_ALIVE = 4


class BusError(Exception):
    """The bus cannot be opened: a malformed endpoint, or no router answers there. One line, with the fix."""


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (for the embedded router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def common_settings(conf: Any) -> None:
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    conf.insert_json5("transport/link/tx/keep_alive", str(KEEP_ALIVE))
    conf.insert_json5("timestamping/enabled", "false")


def tls_settings(conf: Any, files: TlsFiles, side: str) -> None:
    """Mutual TLS on this session's links: check the other side against the CA and present our own
    certificate (``side``: ``listen`` for a router, ``connect`` for a client)."""
    conf.insert_json5(
        "transport/link/tls",
        json.dumps(
            {
                "root_ca_certificate": str(files.root_ca_certificate),
                "enable_mtls": True,
                f"{side}_certificate": str(files.certificate),
                f"{side}_private_key": str(files.private_key),
            }
        ),
    )


def router_config(
    listen: str | list[str], security: RouterSecurity | None = None, site_config: str | Path | None = None
) -> Any:
    """A zenoh router listening on ``listen`` (e.g. ``tcp/127.0.0.1:7447``), no scouting.

    ``security``: admit only the identities of its usrpwd dictionary (or, with ``security.tls``, only
    clients whose certificate the CA signed: mutual TLS) and apply its access control (default deny). ``site_config``: a zenoh JSON5 config file (a site's own router settings) that ours is
    merged over: the file's settings stay unless the fleet sets the same one.
    """
    import zenoh

    if site_config is not None:
        try:
            conf = zenoh.Config.from_file(str(site_config))
        except (zenoh.ZError, OSError, ValueError) as exc:
            raise BusError(f"--zenoh-config {site_config}: {str(exc).split(' at /', 1)[0]}") from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("router"))
    conf.insert_json5("listen/endpoints", json.dumps([listen] if isinstance(listen, str) else listen))
    conf.insert_json5("connect/endpoints", "[]")
    common_settings(conf)
    # A router opens only after waiting this long for peers to scout (500 ms by default); with
    # scouting off there is no one to wait for, and the wait would be a quarter of a short trial's start.
    conf.insert_json5("scouting/delay", "0")
    if security is not None:
        if security.dictionary_file is not None:
            conf.insert_json5(
                "transport/auth/usrpwd", json.dumps({"dictionary_file": str(security.dictionary_file)})
            )
        if security.tls is not None:
            tls_settings(conf, security.tls, "listen")
        if security.access_control is not None:
            conf.insert_json5("access_control", json.dumps(security.access_control))
    return conf


def client_config(connect: str, credentials: Credentials | None = None) -> Any:
    """A zenoh client of the router at ``connect``, authenticated as ``credentials`` if given."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps([connect]))
    conf.insert_json5("listen/endpoints", "[]")
    common_settings(conf)
    if credentials is not None and credentials.password is not None:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(credentials.usrpwd()))
    if credentials is not None and credentials.tls is not None:
        tls_settings(conf, credentials.tls, "connect")
    return conf


def answers(endpoint: str, timeout_s: float = 1.0) -> bool:
    """True if something accepts a TCP connection at a ``tcp/HOST:PORT`` or ``tls/HOST:PORT`` endpoint."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.split("#", 1)[0].rpartition(":")
    if proto not in ("tcp", "tls") or not port.isdigit():
        return False
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return True
    except OSError:
        return False


def local_endpoint(listen: str) -> str:
    """Where a process on this machine reaches a router listening on ``listen``: a wildcard address
    (``0.0.0.0``, ``[::]``) becomes the loopback one, any other stays.

    >>> local_endpoint("tls/0.0.0.0:7447"), local_endpoint("tls/10.0.0.5:7447")
    ('tls/127.0.0.1:7447', 'tls/10.0.0.5:7447')
    """
    proto, _, addr = listen.partition("/")
    host, _, port = addr.rpartition(":")
    host = {"0.0.0.0": "127.0.0.1", "[::]": "[::1]"}.get(host, host)
    return f"{proto}/{host}:{port}"
