"""A fleet over several machines: mutual TLS, ``fleet certs``, ``fleet run --listen``, ``fleet join``.

The checks of the flags and of the certificates folder run in-process; the bus tests start a router with
the run's certificates; the fleet test makes two network namespaces joined by a veth pair (addresses
that exist only inside them, removed at the end), runs the launcher in one with ``--listen`` over mTLS
and ``fleet join`` with both controllers in the other, and compares the digest with the same config run
on one machine.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from procs import processes_of

from fleet.bus import BusError, EmbeddedRouter, ZenohBus
from fleet.config import load_config
from fleet.keys import SIMSERVER, Keys, controller_name
from fleet.security import ENV_VAR, parse_credentials
from fleet.tools.access.certs import CertsError, check_folder, make_certs
from fleet.tools.access.names import ROUTER, common_name, identities
from fleet.tools.access.security import RunCredentials, access_control
from fleet.tools.run.options import check_network
from fleet.zenoh_config import free_tcp_port

ROOT = Path(__file__).resolve().parents[1]
A1 = ROOT / "configs" / "maps" / "a1_figure8.yaml"
ROBOTS = ("r1", "r2")


def _config(tmp_path: Path) -> Path:
    cfg = tmp_path / "multi.yaml"
    cfg.write_text(
        f"""
map: {{path: {A1}, cell_m: 0.15}}
sim: {{seed: 1, dt_s: 0.1, duration_s: 3.0, mode: lockstep}}
robots:
  - {{id: r1, start: {{x_m: 8.5, y_m: 1.1, theta_deg: 180}}}}
  - {{id: r2, start: {{x_m: 11.5, y_m: 1.1, theta_deg: 0}}}}
target: {{behaviour: wander, start: {{x_m: 10.0, y_m: 10.9, theta_deg: 0}}}}
controller: {{particles: 300, force_subset: 50}}
logging: {{dir: {tmp_path / "logs"}, compression: none}}
"""
    )
    return cfg


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("certs") / "run"
    make_certs(folder, identities(ROBOTS, bridge=False), hosts=["10.201.0.1"])
    return folder


# ------------------------------------------------------------------------------------------------
# the certificates folder and the flags


def test_certs_are_private_and_named_by_identity(certs: Path) -> None:
    assert stat.S_IMODE(certs.stat().st_mode) == 0o700
    names = {p.name for p in certs.iterdir()}
    assert {"ca.pem", "ca.key", "router.pem", "router.key"} <= names
    for name in identities(ROBOTS, bridge=False):
        assert {f"{common_name(name)}.pem", f"{common_name(name)}.key"} <= names
    for path in certs.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    from cryptography import x509

    cert = x509.load_pem_x509_certificate((certs / "controller-r2.pem").read_bytes())
    assert cert.subject.rfc4514_string() == "CN=controller-r2"


def test_a_missing_file_or_folder_is_one_line(certs: Path, tmp_path: Path) -> None:
    with pytest.raises(CertsError, match="no such folder"):
        check_folder(tmp_path / "nope", [ROUTER])
    partial = tmp_path / "partial"
    partial.mkdir(mode=0o700)
    shutil.copy(certs / "ca.pem", partial / "ca.pem")
    with pytest.raises(CertsError, match=r"controller-r1\.pem is missing"):
        check_folder(partial, [controller_name("r1")])
    with pytest.raises(CertsError, match="not an empty folder"):
        make_certs(certs, [SIMSERVER])


def test_the_flags_are_checked_together(certs: Path, tmp_path: Path) -> None:
    cfg = load_config(_config(tmp_path))
    with pytest.raises(ValueError, match="off loopback the router takes TLS only"):
        check_network(cfg, None, "tcp/0.0.0.0:7447", None, None, False)
    with pytest.raises(ValueError, match="TLS needs --certs"):
        check_network(cfg, None, "tls/0.0.0.0:7447", None, None, False)
    with pytest.raises(ValueError, match="r9 not in the config's robots"):
        check_network(cfg, None, "tls/0.0.0.0:7447", str(certs), "r9", False)
    with pytest.raises(ValueError, match="over TLS"):
        check_network(cfg, None, None, None, "r2", False)
    assert check_network(cfg, None, "tcp/127.0.0.1:7447", None, None, False) == ((), None)
    assert check_network(cfg, None, "tls/0.0.0.0:7447", str(certs), "r2", False) == (("r2",), certs)


def test_fleet_run_refuses_plain_tcp_off_loopback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(_config(tmp_path)), "--listen", "tcp/0.0.0.0:7447"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "TLS only" in proc.stderr


def test_fleet_join_refuses_a_bad_certs_folder(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable, "-m", "fleet.tools", "join", str(_config(tmp_path)), "--connect",
            "tls/127.0.0.1:7447", "--robots", "r2", "--certs", str(tmp_path / "none"), "--run-id", "x",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "no such folder" in proc.stderr


# ------------------------------------------------------------------------------------------------
# a real router over mutual TLS


def test_mtls_admits_certified_identities_only(certs: Path, tmp_path: Path) -> None:
    keys = Keys("tls")
    names = identities(ROBOTS, bridge=False)
    with RunCredentials("tls", names, base=tmp_path, certs=certs) as rc:
        assert rc.dictionary is None and rc.passwords() == []
        acl = access_control(keys, ROBOTS, bridge=False, by_certificate=True)
        assert {s["cert_common_names"][0] for s in acl["subjects"]} == {common_name(n) for n in names}
        creds = parse_credentials(rc.secret(controller_name("r1")), "test")
        assert creds.tls is not None and creds.password is None
        with EmbeddedRouter(listen=f"tls/0.0.0.0:{free_tcp_port()}", security=rc.router(acl)) as router:
            assert router.endpoint.startswith("tls/127.0.0.1:")
            with ZenohBus(router.endpoint, credentials=rc.of(controller_name("r1"))) as bus:
                assert bus.alive_now(keys.alive_all(), timeout_s=0.5) == set()
                assert router.clients() == {"controller-r1": "127.0.0.1"}  # who, from where
            with pytest.raises(BusError, match="refused a session without credentials"):
                ZenohBus(router.endpoint, credentials=None)


@pytest.mark.integration
def test_the_launcher_names_a_robot_that_does_not_join(certs: Path, tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "fleet.tools", "run", str(cfg), "--listen", f"tls/127.0.0.1:{free_tcp_port()}",
         "--certs", str(certs), "--remote-robots", "r2", "--join-timeout-s", "3", "--run-id", "lonely",
         "--no-progress"],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    assert "controller r2 did not join within 3 s" in proc.stderr
    assert "run lonely failed: controller r2: did not join" in proc.stderr
    assert not processes_of("lonely", cfg)


def test_fleet_join_asks_for_the_run_before_starting_anything(
    certs: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from fleet.tools.run.join import join_command

    names = identities(ROBOTS, bridge=False)
    acl = access_control(Keys("nobody"), ROBOTS, bridge=False, by_certificate=True)
    with (
        RunCredentials("nobody", names, base=tmp_path, certs=certs) as rc,
        EmbeddedRouter(listen=f"tls/127.0.0.1:{free_tcp_port()}", security=rc.router(acl)) as router,
    ):
        code = join_command(
            str(_config(tmp_path)), connect=router.endpoint, robots="r2", certs=str(certs), run_id="nobody"
        )
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no fleet run with this run id" in err
    assert not (tmp_path / "logs" / "nobody").exists()  # nothing was started


# ------------------------------------------------------------------------------------------------
# two machines: two network namespaces


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=30)


@contextlib.contextmanager
def _two_hosts():
    """Two network namespaces joined by a veth pair: 10.201.0.1 in the first, 10.201.0.2 in the second."""
    tag = f"{os.getpid() % 100000}"
    a, b = f"sfa{tag}", f"sfb{tag}"
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and the ip command")
    try:
        _ip("netns", "add", a)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"cannot make a network namespace here (ip netns add: {exc.stderr.strip()})")
    made = [a]
    try:
        _ip("netns", "add", b)
        made.append(b)
        _ip("link", "add", f"v{a}", "type", "veth", "peer", "name", f"v{b}")
        _ip("link", "set", f"v{a}", "netns", a)
        _ip("link", "set", f"v{b}", "netns", b)
        for ns, addr in ((a, "10.201.0.1/24"), (b, "10.201.0.2/24")):
            _ip("-n", ns, "addr", "add", addr, "dev", f"v{ns}")
            _ip("-n", ns, "link", "set", f"v{ns}", "up")
            _ip("-n", ns, "link", "set", "lo", "up")
        yield a, b
    finally:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30, check=False)


def _digest(out: str) -> str:
    m = re.search(r"wire digest\s+([0-9a-f]{64})", out)
    assert m, out
    return m.group(1)


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.mark.integration
def test_two_machines_over_mtls_give_the_same_digest(certs: Path, tmp_path: Path) -> None:
    cfg = _config(tmp_path)
    fleet = [sys.executable, "-m", "fleet.tools"]
    ref = subprocess.run(
        [*fleet, "run", str(cfg), "--run-id", "one-host", "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert ref.returncode == 0, ref.stderr
    # the other machine gets the CA certificate and its own robots' files, not the CA key
    theirs = tmp_path / "joiner-certs"
    theirs.mkdir(mode=0o700)
    for name in ["ca.pem", *(f"controller-{r}.{x}" for r in ROBOTS for x in ("pem", "key"))]:
        shutil.copy2(certs / name, theirs / name)
    run_id = "two-hosts"
    with _two_hosts() as (a, b):
        launcher = subprocess.Popen(
            ["ip", "netns", "exec", a, *fleet, "run", str(cfg), "--listen", "tls/10.201.0.1:7447",
             "--certs", str(certs), "--remote-robots", "r1,r2", "--run-id", run_id, "--no-progress"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        )  # fmt: skip
        joiner: subprocess.Popen[str] | None = None
        try:
            assert launcher.stderr is not None
            said = []
            for line in launcher.stderr:  # the launcher says when it waits for joiners
                said.append(line)
                if "to join" in line:
                    break
            assert any("to join" in s for s in said), "".join(said)
            joiner = subprocess.Popen(
                ["ip", "netns", "exec", b, *fleet, "join", str(cfg), "--connect", "tls/10.201.0.1:7447",
                 "--robots", "r1,r2", "--certs", str(theirs), "--run-id", run_id],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
            )  # fmt: skip
            cmdlines: list[bytes] = []
            deadline = time.monotonic() + 240.0
            while launcher.poll() is None and time.monotonic() < deadline:
                for pid in processes_of(run_id, cfg):
                    with contextlib.suppress(OSError):
                        cmdlines.append(Path(f"/proc/{pid}/cmdline").read_bytes())
                time.sleep(0.2)
            out, err = launcher.communicate(timeout=60)
            _jout, jerr = joiner.communicate(timeout=60)
        finally:
            _stop(launcher)
            if joiner is not None:
                _stop(joiner)
    assert launcher.returncode == 0, "".join(said) + err
    assert joiner.returncode == 0, jerr
    assert "controller r1 joined" in err and "controller r2 joined" in err
    assert "joined from 10.201.0.2: controller r1, controller r2" in out, out
    assert "mutual TLS on tls/10.201.0.1:7447" in out
    assert _digest(out) == _digest(ref.stdout)
    # no key on any command line, in the log or the process logs
    secrets = [p.read_bytes() for p in certs.glob("*.key")]
    assert len(cmdlines) >= 3  # launcher side and joiner side were both seen
    for cmdline in cmdlines:
        assert ENV_VAR.encode() not in cmdline and b"PRIVATE KEY" not in cmdline
    data = (tmp_path / "logs" / f"{run_id}.mcap").read_bytes()
    assert b"PRIVATE KEY" not in data and not any(s in data for s in secrets)
    for log in (tmp_path / "logs" / run_id).iterdir():
        assert b"PRIVATE KEY" not in log.read_bytes(), log
    assert not processes_of(run_id, cfg)
