"""Security of a run: identities, credentials and the router's access control, against a real router.

The bus-level tests start a router with the rules a run of robots r1 and r2 gets, and clients with the
identities the launcher would hand out; what one identity must not do is checked by listening with
another that may (the recorder's, which reads the whole run; the simulator's, which reads commands). The
fleet test runs ``fleet run`` and looks at every process's command line, the credentials folder and the
MCAP while and after it runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from procs import processes_of

from fleet import wire
from fleet.bus import BusError, EmbeddedRouter, Inbox, Message, ZenohBus
from fleet.keys import RECORDER, SIMSERVER, Keys, controller_name
from fleet.security import (
    ENV_VAR,
    Credentials,
    CredentialsError,
    credentials_from_env,
    load_credentials,
    parse_credentials,
    save_credentials,
)
from fleet.tools.access.names import LAUNCHER, identities
from fleet.tools.access.security import RunCredentials, access_control, grants
from fleet.tools.formats.mcaplog import read_summary

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"
ROBOTS = ("r1", "r2")
SETTLE_S = 0.6  # declarations reach the router and back


@pytest.fixture
def secured(tmp_path: Path):
    keys = Keys("sec")
    with RunCredentials("sec", identities(ROBOTS, bridge=True), base=tmp_path) as rc:
        acl = access_control(keys, ROBOTS, bridge=True)
        with EmbeddedRouter(security=rc.router(acl)) as router:
            yield keys, rc, router.endpoint


def _received(inbox: Inbox, wait_s: float = SETTLE_S) -> list[Message]:
    time.sleep(wait_s)
    return [m for m in inbox.drain() if isinstance(m, Message)]


def _wait_matched(bus: ZenohBus, key: str, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if bus.matched(key):
            return True
        time.sleep(0.02)
    return False


# ------------------------------------------------------------------------------------------------
# the rules, from the key space


def test_rules_come_from_the_key_space() -> None:
    keys = Keys("demo")
    acl = access_control(keys, ROBOTS, bridge=True)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    for rule in acl["rules"]:
        assert rule["permission"] == "allow"
        for ke in rule["key_exprs"]:
            assert ke.startswith(keys.prefix + "/"), ke  # nothing outside the run
    by_id = {r["id"]: r for r in acl["rules"]}

    def keys_of(name: str, message: str, flow: str) -> set[str]:
        """The data keys of a rule (a publisher's history and heartbeats, under @adv, are checked below)."""
        return {ke for ke in all_keys_of(name, message, flow) if "/@adv/" not in ke}

    def all_keys_of(name: str, message: str, flow: str) -> set[str]:
        rule = by_id.get(f"{name} {message} {flow}")
        return set(rule["key_exprs"]) if rule else set()

    r2 = controller_name("r2")
    assert keys_of(r2, "put", "ingress") == {
        keys.cmd("r2"),
        keys.share("r2"),
        keys.cloud("r2"),
        keys.stats(r2),
    }
    assert keys_of(r2, "declare_subscriber", "ingress") == {keys.sense("r2"), keys.clock, keys.share("r1")}
    assert keys_of(r2, "liveliness_token", "ingress") == {keys.alive("controller", "r2")}
    assert keys_of(r2, "query", "ingress") == {keys.map}
    assert keys_of(SIMSERVER, "put", "ingress") >= {
        keys.sense("r1"),
        keys.sense("r2"),
        keys.truth,
        keys.clock,
    }
    assert keys_of(SIMSERVER, "declare_queryable", "ingress") == {keys.map}
    assert keys_of(SIMSERVER, "declare_subscriber", "ingress") >= {keys.cmd("r1"), keys.cmd("r2")}
    assert keys_of(RECORDER, "declare_subscriber", "ingress") == {keys.everything}
    assert keys_of(LAUNCHER, "declare_subscriber", "ingress") >= {keys.clock}
    # only the simulator answers the map and puts sense, truth, clock
    for name in identities(ROBOTS, bridge=True):
        if name != SIMSERVER:
            puts = keys_of(name, "put", "ingress")
            assert not puts & {keys.truth, keys.clock, keys.sense("r1"), keys.sense("r2")}, name
            assert not keys_of(name, "declare_queryable", "ingress"), name
    # no controller reads truth or another robot's sense or cmd, even by a wide expression
    for rid in ROBOTS:
        subs = keys_of(controller_name(rid), "declare_subscriber", "ingress")
        assert keys.truth not in subs and keys.everything not in subs
        assert not {keys.sense(m) for m in ROBOTS if m != rid} & subs
        assert not {keys.cmd(m) for m in ROBOTS} & subs
    # a publisher serves its own history and heartbeats, under its own keys' @adv space and no other;
    # the recorder alone asks for histories (the run's whole @adv space)
    run_adv = f"{keys.everything}/@adv/**"
    for name in identities(ROBOTS, bridge=True):
        puts = keys_of(name, "put", "ingress")
        history = {f"{ke}/@adv/**" for ke in puts}
        assert all_keys_of(name, "put", "ingress") == puts | history, name
        assert (
            all_keys_of(name, "declare_queryable", "ingress") - keys_of(name, "declare_queryable", "ingress")
            == history
        ), name
        assert all_keys_of(name, "reply", "ingress") >= puts, name
        if name != RECORDER:
            assert run_adv not in all_keys_of(name, "query", "ingress"), name
            assert not all_keys_of(name, "declare_subscriber", "ingress") & {run_adv}, name
    assert run_adv in all_keys_of(RECORDER, "query", "ingress")
    assert run_adv in all_keys_of(RECORDER, "declare_subscriber", "ingress")
    # one subject and one policy per identity, named by its usrpwd user name
    assert [s["usernames"] for s in acl["subjects"]] == [[n] for n in grants(keys, ROBOTS)]
    assert {p["id"] for p in acl["policies"]} == set(grants(keys, ROBOTS))


def test_the_foxglove_tap_reads_the_run_and_its_map_and_puts_nothing() -> None:
    from fleet.keys import FOXGLOVE

    keys = Keys("demo")
    assert FOXGLOVE not in grants(keys, ROBOTS) and FOXGLOVE not in identities(ROBOTS, bridge=True)
    assert identities(ROBOTS, bridge=False, foxglove=True)[-1] == FOXGLOVE
    g = grants(keys, ROBOTS, bridge=False, foxglove=True)
    assert sorted(g[FOXGLOVE]) == sorted(
        [
            ("token", keys.alive_of(FOXGLOVE)),
            ("watch", keys.alive_all()),
            ("subscribe", keys.everything),
            ("query", keys.map),
        ]
    )
    acl = access_control(keys, ROBOTS, bridge=False, foxglove=True)
    assert {p["id"] for p in acl["policies"]} == set(identities(ROBOTS, bridge=False, foxglove=True))
    assert f"{FOXGLOVE} put ingress" not in {r["id"] for r in acl["rules"]}  # it sends nothing


def test_the_ros2_mirror_reads_the_run_and_its_map_and_puts_nothing() -> None:
    from fleet.keys import ROS_MIRROR

    keys = Keys("demo")
    assert ROS_MIRROR not in grants(keys, ROBOTS) and ROS_MIRROR not in identities(ROBOTS, bridge=True)
    assert identities(ROBOTS, bridge=False, ros=True)[-1] == ROS_MIRROR
    g = grants(keys, ROBOTS, bridge=False, ros=True)
    assert sorted(g[ROS_MIRROR]) == sorted(
        [
            ("token", keys.alive_of(ROS_MIRROR)),
            ("watch", keys.alive_all()),
            ("subscribe", keys.everything),
            ("query", keys.map),
        ]
    )
    acl = access_control(keys, ROBOTS, bridge=False, ros=True)
    assert f"{ROS_MIRROR} put ingress" not in {r["id"] for r in acl["rules"]}  # it sends nothing


def test_no_identity_is_written_and_the_routers_users_go_once_it_has_read_them(tmp_path: Path) -> None:
    rc = RunCredentials("x", identities(ROBOTS, bridge=False), base=tmp_path)
    try:
        assert stat.S_IMODE(rc.folder.stat().st_mode) == 0o700
        assert rc.dictionary is not None and stat.S_IMODE(rc.dictionary.stat().st_mode) == 0o600
        assert [p.name for p in rc.folder.iterdir()] == [rc.dictionary.name]  # no identity file
        creds = parse_credentials(rc.secret(controller_name("r1")), "test")
        assert creds == rc.of(controller_name("r1"))
        assert creds.password is not None and creds.password not in repr(creds)
        assert len(set(rc.passwords())) == len(rc.passwords())  # one secret per identity
        with EmbeddedRouter(security=rc.router(access_control(Keys("x"), ROBOTS, bridge=False))):
            rc.forget_dictionary()
            assert not any(rc.folder.iterdir())
    finally:
        rc.close()
    assert not rc.folder.exists()


def test_a_child_reads_its_identity_from_its_own_pipe_once(tmp_path: Path) -> None:
    """The launcher's hand-over: the secret on a pipe only that child inherits, the variable naming the
    descriptor (never a path or the secret); the child reads it once, and nothing is left to read."""
    from fleet.tools.run.children import Child

    rc = RunCredentials("x", identities(ROBOTS, bridge=False), base=tmp_path)
    probe = (
        "import os; from fleet.security import ENV_VAR, credentials_from_env as c; "
        "v = os.environ[ENV_VAR]; a = c(); b = c(); "
        "print(v, a.user, a == b, ENV_VAR in os.environ, os.readlink('/proc/self/fd/' + v[3:]) != os.devnull)"
    )
    child = Child("controller/r1", [sys.executable, "-c", probe], tmp_path / "probe.log")
    try:
        child.start({**os.environ, "PYTHONPATH": str(ROOT)}, rc.secret(controller_name("r1")))
        assert child.proc is not None and child.proc.wait(timeout=60) == 0, child.tail()
    finally:
        child.close()
        rc.close()
    value, user, same, still_named, fd_open = (tmp_path / "probe.log").read_text().split()
    password = rc.of(controller_name("r1")).password
    assert value.startswith("fd:") and password is not None and password not in value
    assert (user, same, still_named, fd_open) == (controller_name("r1"), "True", "False", "False")


def test_a_bad_handed_identity_is_one_line() -> None:
    with pytest.raises(CredentialsError, match=r"FLEET_ZENOH_CREDENTIALS=fd:9999: cannot read it"):
        credentials_from_env({ENV_VAR: "fd:9999"})
    with pytest.raises(CredentialsError, match="not a credentials file"):
        parse_credentials("[]", "the trial's credentials")


def test_a_credentials_file_others_can_read_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "me.json"
    path.write_text(json.dumps({"user": "u", "password": "p"}))
    path.chmod(0o644)
    with pytest.raises(CredentialsError, match="chmod 600"):
        load_credentials(path)
    path.chmod(0o600)
    assert load_credentials(path) == Credentials("u", "p")


# ------------------------------------------------------------------------------------------------
# a real router with the run's rules


def test_a_client_without_credentials_cannot_open_a_session(secured, monkeypatch) -> None:
    keys, rc, endpoint = secured
    monkeypatch.delenv(ENV_VAR, raising=False)
    with pytest.raises(BusError, match="refused a session without credentials"):
        ZenohBus(endpoint)
    with pytest.raises(BusError, match="refused the credentials"):
        ZenohBus(endpoint, credentials=Credentials(controller_name("r1"), "not-the-password"))
    with pytest.raises(BusError, match="refused the credentials"):
        ZenohBus(endpoint, credentials=Credentials("intruder", rc.of(SIMSERVER).password))
    # nothing to read either: the recorder, which may read everything, stays alone
    with (
        ZenohBus(endpoint, credentials=rc.of(RECORDER)) as rec,
        ZenohBus(endpoint, credentials=rc.of(SIMSERVER)) as sim,
    ):
        inbox = Inbox()
        rec.subscribe(keys.everything, inbox)
        assert _wait_matched(sim, keys.truth)
        sim.publish(keys.truth, b"truth")
        assert [m.key for m in _received(inbox)] == [keys.truth]


def test_credentials_from_a_file_the_environment_names(secured, monkeypatch, tmp_path) -> None:
    """How a process run by hand is given its identity: a 0600 file named by the variable."""
    _keys, rc, endpoint = secured
    path = tmp_path / "recorder.json"
    save_credentials(rc.of(RECORDER), path)
    monkeypatch.setenv(ENV_VAR, str(path))
    with ZenohBus(endpoint) as bus:
        assert bus.user == RECORDER


def test_r2_cannot_command_r1_or_end_the_run(secured) -> None:
    keys, rc, endpoint = secured
    with (
        ZenohBus(endpoint, credentials=rc.of(RECORDER)) as rec,
        ZenohBus(endpoint, credentials=rc.of(SIMSERVER)) as sim,
        ZenohBus(endpoint, credentials=rc.of(controller_name("r1"))) as r1,
        ZenohBus(endpoint, credentials=rc.of(controller_name("r2"))) as r2,
    ):
        seen_by_rec, seen_by_sim, seen_by_r1 = Inbox(), Inbox(), Inbox()
        rec.subscribe(keys.everything, seen_by_rec)
        for rid in ROBOTS:
            sim.subscribe(keys.cmd(rid), seen_by_sim)
        r1.subscribe(keys.clock, seen_by_r1)
        assert _wait_matched(r2, keys.cmd("r2"))  # r2's own command goes through ...
        final = wire.encode_clock(tick=7, stamp_ns=700_000_000, last_tick=7)
        r2.publish(keys.cmd("r1"), b"forged command")  # ... but not one for r1,
        r2.publish(keys.clock, final)  # nor the final clock
        r2.publish(keys.truth, b"forged truth")
        r2.publish(keys.share("r1"), b"forged share")
        r2.publish(keys.cmd("r2"), b"own command")
        assert _wait_matched(sim, keys.clock)
        sim.publish(keys.clock, wire.encode_clock(tick=0, stamp_ns=0, last_tick=7))
        got = _received(seen_by_rec)
        assert [(m.key, m.payload) for m in got] == [
            (keys.cmd("r2"), b"own command"),
            (keys.clock, got[1].payload),
        ]
        assert [m.payload for m in _received(seen_by_sim, 0.0)] == [b"own command"]
        clocks = _received(seen_by_r1, 0.0)
        assert len(clocks) == 1 and clocks[0].payload != final  # the simulator's tick 0 only


def test_r2_subscriptions_outside_its_rules_get_nothing(secured) -> None:
    keys, rc, endpoint = secured
    with (
        ZenohBus(endpoint, credentials=rc.of(SIMSERVER)) as sim,
        ZenohBus(endpoint, credentials=rc.of(controller_name("r2"))) as r2,
        ZenohBus(endpoint, credentials=rc.of(RECORDER)) as rec,
    ):
        stolen, own, tapped = Inbox(), Inbox(), Inbox()
        r2.subscribe(keys.truth, stolen)
        r2.subscribe(keys.sense("r1"), stolen)
        r2.subscribe(keys.everything, stolen)
        r2.subscribe(keys.sense("r2"), own)
        rec.subscribe(keys.everything, tapped)
        assert _wait_matched(sim, keys.sense("r2"))
        time.sleep(SETTLE_S)
        sim.publish(keys.truth, b"truth")
        sim.publish(keys.sense("r1"), b"r1's scan")
        sim.publish(keys.sense("r2"), b"r2's scan")
        assert [m.payload for m in _received(own)] == [b"r2's scan"]
        # the wide subscription sees what r2 may read anyway (its client session hands its own sense to
        # every matching subscriber), never truth or r1's scan
        assert {m.key for m in _received(stolen, 0.0)} <= {keys.sense("r2")}
        assert len(_received(tapped, 0.0)) == 3
        # and r2 cannot pose as the simulator
        with pytest.raises(BusError):
            ZenohBus(endpoint, credentials=Credentials(SIMSERVER, rc.of(controller_name("r2")).password))


def test_the_map_is_answered_by_the_simulator_alone(secured) -> None:
    keys, rc, endpoint = secured
    with (
        ZenohBus(endpoint, credentials=rc.of(controller_name("r1"))) as r1,
        ZenohBus(endpoint, credentials=rc.of(controller_name("r2"))) as r2,
    ):
        r2.serve(keys.map, lambda: b"forged map")
        time.sleep(SETTLE_S)
        assert r1.query(keys.map, timeout_s=0.5) is None
    with (
        ZenohBus(endpoint, credentials=rc.of(SIMSERVER)) as sim,
        ZenohBus(endpoint, credentials=rc.of(controller_name("r1"))) as r1,
    ):
        sim.serve(keys.map, lambda: b"the map")
        time.sleep(SETTLE_S)
        assert r1.query(keys.map, timeout_s=2.0) == b"the map"
        assert r1.query(keys.truth, timeout_s=0.3) is None


# ------------------------------------------------------------------------------------------------
# a real fleet


def _short_config(tmp_path: Path) -> Path:
    cfg = tmp_path / "secure.yaml"
    cfg.write_text(
        f"""
map: {{path: {A1}, cell_m: 0.15}}
sim: {{seed: 1, dt_s: 0.1, duration_s: 6.0, mode: lockstep}}
robots:
  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1, theta_deg: 180}}}}
  - {{id: r2, start: {{x_m: 11.5, y_m: 1.1, theta_deg: 0}}}}
target: {{behaviour: wander, start: {{x_m: 10.0, y_m: 10.9, theta_deg: 0}}}}
controller: {{particles: 500, force_subset: 50}}
logging: {{dir: {tmp_path / "logs"}, compression: none}}
"""
    )
    return cfg


@pytest.mark.integration
@pytest.mark.own_fork_server  # its children are looked for among the launcher's descendants
def test_a_fleet_hands_each_child_its_own_identity_and_leaves_none_to_read(tmp_path: Path) -> None:
    cfg = _short_config(tmp_path)
    run_id = "secure-run"
    launcher = subprocess.Popen(
        [sys.executable, "-m", "fleet.tools", "run", str(cfg), "--run-id", run_id, "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    cmdlines: dict[int, bytes] = {}
    parents: dict[int, int] = {}  # pid -> its parent's
    handed: dict[int, str] = {}  # pid -> what its FLEET_ZENOH_CREDENTIALS says
    open_at_end: dict[int, bool] = {}  # pid -> its descriptor still the pipe at the last look
    seen_files: set[str] = set()  # anything in the run's private folder while a child was up
    base = Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir())
    deadline = time.monotonic() + 120.0
    while launcher.poll() is None and time.monotonic() < deadline:
        children = processes_of(run_id, cfg)
        for pid in children:
            try:
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
                parents[pid] = int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
                environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            except OSError:
                continue
            if cmdline:  # empty once the process is exiting (its memory gone): keep the last it had
                cmdlines[pid] = cmdline
            for entry in environ:
                if entry.startswith(ENV_VAR.encode() + b"="):
                    handed[pid] = value = entry.split(b"=", 1)[1].decode()
                    if value.startswith("fd:"):  # looked at, never read: reading it would take it
                        with contextlib.suppress(OSError):
                            link = os.readlink(f"/proc/{pid}/fd/{value[3:]}")
                            open_at_end[pid] = link != os.devnull  # read: the number now holds /dev/null
        up = [pid for pid in children if pid in handed]  # children of the launcher, not the launcher
        for folder in base.glob(f"fleet-{run_id}-*") if up else ():  # a child is up: look in it
            with contextlib.suppress(OSError):
                seen_files.update(str(p) for p in folder.iterdir())
        time.sleep(0.05)
    out, err = launcher.communicate(timeout=60.0)
    assert launcher.returncode == 0, err
    assert "security         usrpwd" in out
    # every child was handed its identity on a descriptor, and none was left for another to read
    assert len(handed) >= 4 and all(v.startswith("fd:") for v in handed.values()), handed
    # forked by the run's fork server (fleet/tools/run/spawner.py), which has no identity of its own
    servers = [pid for pid, line in cmdlines.items() if b"fleet.tools.run.spawner" in line]
    assert len(servers) == 1, (err, {pid: line[:200] for pid, line in cmdlines.items()})
    (forks,) = servers
    assert forks not in handed and all(parents[pid] == forks for pid in handed), (forks, parents)
    # each child read its pipe to the end and closed it at once: no sibling (the same user as every
    # child, as this test is) finds another's secret there once the child is up
    assert len(open_at_end) == len(handed) and not any(open_at_end.values()), open_at_end
    assert not seen_files, seen_files  # no identity file, and the router's users gone before any child
    assert not list(base.glob(f"fleet-{run_id}-*")), "the credentials folder outlives the run"
    for pid, cmdline in cmdlines.items():
        assert ENV_VAR.encode() not in cmdline, pid
    mcap = tmp_path / "logs" / f"{run_id}.mcap"
    data = mcap.read_bytes()  # uncompressed chunks: the bytes are the messages
    assert b"password" not in data
    for log in (tmp_path / "logs" / run_id).iterdir():
        assert b"password" not in log.read_bytes(), log
    assert "password" not in out + err
    summary = read_summary(mcap, ROBOTS)
    assert summary.ticks == 60 and summary.missed_commands == 0
    assert not processes_of(run_id, cfg)


@pytest.mark.integration
def test_security_none_runs_open_and_says_so(tmp_path: Path) -> None:
    cfg = _short_config(tmp_path)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet.tools",
            "run",
            str(cfg),
            "--no-progress",
            "--set",
            "security.mode=none",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert "security         none (security.mode: none)" in proc.stdout


# ------------------------------------------------------------------------------------------------
# a site's own router settings (fleet run --zenoh-config FILE)


def test_a_site_config_is_merged_under_the_fleet_settings(tmp_path: Path, secured) -> None:
    from fleet.zenoh_config import router_config

    _keys, rc, _endpoint = secured
    site = tmp_path / "site.json5"
    site.write_text(
        """{
  // the site's own settings stay ...
  metadata: { name: "site-router" },
  queries_default_timeout: 1234,
  // ... unless the fleet sets the same one
  scouting: { multicast: { enabled: true } },
  listen: { endpoints: ["tcp/0.0.0.0:7447"] },
}"""
    )
    acl = access_control(Keys("sec"), ROBOTS)
    conf = router_config("tcp/127.0.0.1:0", rc.router(acl), site)
    assert json.loads(conf.get_json("metadata")) == {"name": "site-router"}
    assert json.loads(conf.get_json("queries_default_timeout")) == 1234
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    # and a router starts from it, still refusing strangers
    with EmbeddedRouter(security=rc.router(acl), site_config=site) as router:
        with pytest.raises(BusError, match="without credentials"):
            ZenohBus(router.endpoint, credentials=None)
        with ZenohBus(router.endpoint, credentials=rc.of(RECORDER)):
            pass
    bad = tmp_path / "bad.json5"
    bad.write_text("{ this is not json5")
    with pytest.raises(BusError, match="--zenoh-config"):
        router_config("tcp/127.0.0.1:0", None, bad)


def test_fleet_run_rejects_a_missing_zenoh_config(tmp_path: Path) -> None:
    from fleet.tools.cli import main

    assert main(["run", str(_short_config(tmp_path)), "--zenoh-config", str(tmp_path / "nope.json5")]) == 2
