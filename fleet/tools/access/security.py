"""A run's identities, their credentials and the router's access-control rules, all from the key space.

**Who may do what.** :func:`grants` says, for each identity of a run, which keys it puts, subscribes
to, serves, queries, declares liveliness tokens on and watches, every key built by
:class:`fleet.keys.Keys` (never written here):

- the simulator puts each robot's ``sense``, ``truth`` and ``clock`` (and ``watchdog`` and its own
  ``stats``), answers ``map``,
  and reads each ``robot/<id>/cmd`` (and ``recorded`` and ``lost``);
- ``controller/<id>`` puts its own ``robot/<id>/cmd|share|cloud`` and ``stats/controller/<id>``, declares its own token, reads its own
  ``sense``, the ``clock``, its teammates' ``share`` and queries ``map``; never ``truth``, never another
  robot's ``sense`` or ``cmd``;
- the recorder, the viewer bridge, the Foxglove tap and the ROS 2 mirror read the whole run (``fleet/<run>/**``) and
  query ``map``; the recorder puts ``recorded``;
- the launcher reads ``clock`` and ``watchdog`` and puts ``lost`` (read by the simulator);
- everyone declares its own liveliness token and watches the run's tokens.

Everything else is denied (``default_permission: deny``), and a session without a known identity is
refused before it opens.

**From grants to zenoh rules.** The router applies rules to messages as they enter (``ingress``, from
the client) and leave (``egress``, to the client). :data:`VERBS` turns each grant into those messages, as
measured with zenoh 1.10: to subscribe is to declare a subscriber (ingress) and be sent puts (egress); to
put is to send puts (ingress) and to be told of subscribers (egress ``declare_subscriber`` on the whole
run: without it a client publisher never matches, e.g. the recorder's ``fleet/<run>/**``, and sends
nothing; declarations carry key expressions, never data); to serve is to declare a queryable, be sent
queries and send replies; to query is the mirror; a token is ``liveliness_token`` ingress; to watch
tokens is to declare a liveliness subscriber or query (ingress) and be sent tokens (egress). Each
identity is one subject (its usrpwd user name) with one rule per (message, flow) listing its keys.

**Over mutual TLS** (``fleet run --listen tls/...``) the subject is the common name of the client's
certificate instead (``cert_common_names``, :func:`fleet.tools.access.names.common_name`), and there is no
password on top. Why: a process on another machine (``fleet join``) cannot be handed this run's fresh
passwords, while its certificate and key are there already; the router admits only certificates its CA
signed, and zenoh matches a subject by the certificate's common name (checked with zenoh 1.10: a client
whose certificate names ``controller-r2`` gets controller r2's rules and nothing else). A password on top
would be a second secret to copy to each machine, proving nothing the private key does not.
"""

from __future__ import annotations

import secrets
import shutil
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from fleet.keys import BRIDGE, FOXGLOVE, RECORDER, ROS_MIRROR, SIMSERVER, Keys, controller_name
from fleet.security import (
    Credentials,
    RouterSecurity,
    TlsFiles,
    credentials_json,
    write_private,
)
from fleet.tools.access.names import LAUNCHER, ROUTER, common_name, files_of

#: A grant's verb as the zenoh messages (and their direction at the router) it allows.
VERBS: dict[str, tuple[tuple[str, str], ...]] = {
    "put": (("put", "ingress"),),
    "subscribe": (("declare_subscriber", "ingress"), ("put", "egress")),
    "serve": (("declare_queryable", "ingress"), ("query", "egress"), ("reply", "ingress")),
    "query": (("query", "ingress"), ("reply", "egress")),
    "token": (("liveliness_token", "ingress"),),
    "watch": (
        ("declare_liveliness_subscriber", "ingress"),
        ("liveliness_query", "ingress"),
        ("liveliness_token", "egress"),
    ),
    # a recovering subscription on a key expression K (the recorder's): it watches the publishers'
    # heartbeats and asks their histories under K/@adv/** (verbatim chunks: ``**`` never matches them)
    "recover": (
        ("declare_subscriber", "ingress"),
        ("put", "egress"),
        ("query", "ingress"),
        ("reply", "egress"),
    ),
}

Grant = tuple[str, str]  # (verb, key expression)


def grants(
    keys: Keys, robot_ids: Sequence[str], *, bridge: bool = True, foxglove: bool = False, ros: bool = False
) -> dict[str, list[Grant]]:
    """What each identity of the run may do (see the module docstring)."""
    watchdog, recorded = keys.watchdog, keys.recorded
    every = [("token", ""), ("watch", keys.alive_all())]  # "" is filled with the identity's own token

    def own(name: str, extra: Iterable[Grant]) -> list[Grant]:
        return [(verb, ke or keys.alive_of(name)) for verb, ke in every] + list(extra)

    out: dict[str, list[Grant]] = {
        LAUNCHER: own(LAUNCHER, [("subscribe", keys.clock), ("subscribe", watchdog), ("put", keys.lost)]),
        SIMSERVER: own(
            SIMSERVER,
            [
                *(("put", keys.sense(r)) for r in robot_ids),
                ("put", keys.truth),
                ("put", keys.clock),
                ("put", watchdog),
                ("put", keys.stats(SIMSERVER)),
                ("serve", keys.map),
                *(("subscribe", keys.cmd(r)) for r in robot_ids),
                ("subscribe", recorded),
                ("subscribe", keys.lost),
            ],
        ),
    }
    for rid in robot_ids:
        name = controller_name(rid)
        out[name] = own(
            name,
            [
                ("put", keys.cmd(rid)),
                ("put", keys.share(rid)),
                ("put", keys.cloud(rid)),
                ("put", keys.stats(name)),
                ("subscribe", keys.sense(rid)),
                ("subscribe", keys.clock),
                *(("subscribe", keys.share(m)) for m in robot_ids if m != rid),
                ("query", keys.map),
            ],
        )
    taps = [
        RECORDER,
        *([BRIDGE] if bridge else []),
        *([FOXGLOVE] if foxglove else []),
        *([ROS_MIRROR] if ros else []),
    ]
    for name in taps:
        out[name] = own(name, [("subscribe", keys.everything), ("query", keys.map)])
    out[RECORDER].append(("put", recorded))
    out[RECORDER].append(("recover", keys.everything))
    return out


def _history_rules(keys: Keys, put_key: str) -> list[tuple[str, str, str]]:
    """(message, flow, key expression) that a publisher of ``put_key`` needs for its history and
    heartbeat (:meth:`fleet.bus.ZenohBus.publish`): declare its history's queryable and put heartbeats
    under ``put_key/@adv/**``, be sent a recovering subscriber's queries and declarations (made on the
    whole run's ``@adv`` space) and reply with the kept samples, which carry ``put_key`` itself."""
    adv, run_adv = f"{put_key}/@adv/**", f"{keys.everything}/@adv/**"
    return [
        ("declare_queryable", "ingress", adv),
        ("put", "ingress", adv),
        ("reply", "ingress", put_key),
        ("query", "egress", run_adv),
        ("declare_subscriber", "egress", run_adv),
    ]


def access_control(
    keys: Keys,
    robot_ids: Sequence[str],
    *,
    bridge: bool = True,
    foxglove: bool = False,
    ros: bool = False,
    by_certificate: bool = False,
) -> dict[str, Any]:
    """The router's ``access_control`` section for a run: default deny, one subject per identity (its
    usrpwd user name, or with ``by_certificate`` its certificate's common name)."""

    rules: list[dict[str, Any]] = []
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for name, allowed in grants(keys, robot_ids, bridge=bridge, foxglove=foxglove, ros=ros).items():
        by_message: dict[tuple[str, str], list[str]] = {}
        for verb, ke in allowed:
            for message, flow in VERBS[verb]:
                by_message.setdefault((message, flow), []).append(ke)
            if verb == "put":  # to be told of subscribers, or the publisher never matches
                by_message.setdefault(("declare_subscriber", "egress"), []).append(keys.everything)
                for message, flow, history_ke in _history_rules(keys, ke):
                    by_message.setdefault((message, flow), []).append(history_ke)
            if verb == "recover":  # and the history queries and heartbeats under the key's @adv space
                for message, flow in VERBS[verb]:
                    by_message[(message, flow)].append(f"{ke}/@adv/**")
        ids = []
        for (message, flow), kes in sorted(by_message.items()):
            rule_id = f"{name} {message} {flow}"
            ids.append(rule_id)
            rules.append(
                {
                    "id": rule_id,
                    "messages": [message],
                    "flows": [flow],
                    "permission": "allow",
                    "key_exprs": sorted(set(kes)),
                }
            )
        if by_certificate:
            subjects.append({"id": name, "cert_common_names": [common_name(name)]})
        else:
            subjects.append({"id": name, "usernames": [name]})
        policies.append({"id": name, "rules": ids, "subjects": [name]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


class RunCredentials:
    """Fresh credentials for each identity of one run, handed to each child alone.

    Passwords are 32 random bytes (URL-safe base64), new every run. No identity is written to a file:
    each child gets its own through an inherited pipe (:meth:`fleet.tools.run.children.Child.start`) or, pooled, on its trial line
    (:meth:`secret`), see :mod:`fleet.security`. The router's usrpwd dictionary is the one file, 0600 in
    a private folder (0700, under ``$XDG_RUNTIME_DIR`` when there is one, else the temp dir), written
    before any child starts and deleted as soon as the router has read it (:meth:`forget_dictionary`).

    ``certs`` (a folder of :mod:`fleet.tools.access.certs`, checked by the caller): mutual TLS instead; each
    identity names its certificate and key in that folder, and there is no password or dictionary.
    """

    def __init__(
        self,
        run_id: str,
        names: Sequence[str],
        *,
        base: str | Path | None = None,
        certs: Path | None = None,
    ) -> None:
        import os

        root = base or os.environ.get("XDG_RUNTIME_DIR") or None
        if root is not None and not Path(root).is_dir():
            root = None
        self.folder = Path(tempfile.mkdtemp(prefix=f"fleet-{run_id}-", dir=root))
        self.folder.chmod(0o700)
        self.certs = certs
        if certs is None:
            self.creds = {name: Credentials(name, secrets.token_urlsafe(32)) for name in names}
        else:
            self.creds = {
                name: Credentials(name, tls=TlsFiles(certs / "ca.pem", *files_of(certs, name)))
                for name in names
            }
            self.router_tls = TlsFiles(certs / "ca.pem", *files_of(certs, ROUTER))
        self.dictionary: Path | None = None
        if certs is None:
            self.dictionary = self.folder / "router-users.txt"
            write_private(self.dictionary, "".join(f"{c.user}:{c.password}\n" for c in self.creds.values()))

    def of(self, name: str) -> Credentials:
        return self.creds[name]

    def secret(self, name: str) -> str:
        """``name``'s identity as JSON, for its trial line or its pipe; never for a file or an argument."""
        return credentials_json(self.creds[name])

    def forget_dictionary(self) -> None:
        """The router has read its dictionary: delete it, so no child ever finds the run's passwords."""
        if self.dictionary is not None:
            self.dictionary.unlink(missing_ok=True)

    def router(self, acl: dict[str, Any] | None) -> RouterSecurity:
        return RouterSecurity(self.dictionary, acl, self.router_tls if self.certs is not None else None)

    def passwords(self) -> list[str]:
        return [c.password for c in self.creds.values() if c.password is not None]

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> RunCredentials:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
