"""The run's own zenoh router with its security, built in one step from the run's options.

:func:`start_router` reads ``security.mode`` and the network flags of a
:class:`~fleet.tools.run.options.RunOptions` and returns a :class:`RunRouter`: the embedded router,
the credentials of every process of the run (None without security) and one line for the summary
saying how the run was guarded. Three cases (:mod:`fleet.tools.access.security` has the rules):

- ``usrpwd`` (the default): fresh credentials for each process, access control generated from the key
  space, default deny;
- mutual TLS (``--listen tls/... --certs DIR``): the certificate is the identity, the rules name
  certificate common names; the controllers of ``--remote-robots`` bring their own;
- ``none``: any client of the router may read and write the run.

With ``--connect`` there is no router of the run's own: :func:`connected` says so for the summary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fleet.bus import EmbeddedRouter
from fleet.keys import Keys, controller_name
from fleet.tools.access.names import identities
from fleet.tools.access.security import RunCredentials, access_control
from fleet.tools.run.options import RunOptions


@dataclass
class RunRouter:
    """The run's router (None on someone else's), where its processes connect, the run's credentials
    (None: no security) and how the run is secured."""

    router: EmbeddedRouter | None
    endpoint: str
    credentials: RunCredentials | None
    security: str

    def clients(self) -> dict[str, str]:
        """Who is connected to the run's own router, by name, and from where (empty on another's)."""
        return self.router.clients() if self.router is not None else {}

    def close(self) -> None:
        """Stop the router and delete the credentials it was given."""
        if self.router is not None:
            self.router.close()
        if self.credentials is not None:
            self.credentials.close()


def connected(endpoint: str) -> RunRouter:
    """A run on a router that is not its own: no credentials, and the launcher sets no rules there."""
    return RunRouter(
        None, endpoint, None, f"as the router at {endpoint} has it (the launcher sets no rules there)"
    )


def start_router(options: RunOptions) -> RunRouter:
    """The run's own router, started, with the security ``options`` ask for."""
    cfg, keys, viewer = options.cfg, Keys(options.run_id), options.viewer
    taps = {"bridge": viewer, "foxglove": options.foxglove is not None, "ros": options.ros}
    if options.certs is not None:  # mutual TLS: the certificate is the identity
        names = identities(cfg.robot_ids, **taps)
        remote = {controller_name(r) for r in options.remote_robots}
        credentials = RunCredentials(
            options.run_id, [n for n in names if n not in remote], certs=options.certs
        )
        acl = None
        rules = "no access control (security.mode: none)"
        if cfg.security.mode != "none":
            acl = access_control(keys, cfg.robot_ids, **taps, by_certificate=True)
            rules = f"router access control by certificate name ({len(acl['rules'])} rules, default deny)"
        security = f"mutual TLS on {options.listen}: {len(names)} identities, certificates from {options.certs}; {rules}"
        return _started(credentials, acl, options, security)
    if cfg.security.mode == "none":
        router = EmbeddedRouter(site_config=options.zenoh_config, listen=options.listen)
        return RunRouter(
            router,
            router.endpoint,
            None,
            "none (security.mode: none): any client of the router may read and write the run",
        )
    names = identities(cfg.robot_ids, **taps)
    credentials = RunCredentials(options.run_id, names)
    acl = access_control(keys, cfg.robot_ids, **taps)
    security = (
        f"usrpwd: {len(names)} identities, fresh this run; router access control "
        f"({len(acl['rules'])} rules, default deny)"
    )
    return _started(credentials, acl, options, security)


def _started(
    credentials: RunCredentials, acl: dict[str, Any] | None, options: RunOptions, security: str
) -> RunRouter:
    """The router with ``credentials`` and ``acl``; the credentials are deleted if it does not start."""
    try:
        router = EmbeddedRouter(
            security=credentials.router(acl), site_config=options.zenoh_config, listen=options.listen
        )
    except BaseException:
        credentials.close()
        raise
    credentials.forget_dictionary()  # read by zenoh as the router opened; no child ever sees it
    return RunRouter(router, router.endpoint, credentials, security)
