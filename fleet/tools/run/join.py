"""``fleet join``: start some robots' controllers on this machine, as clients of a run elsewhere.

``fleet join CONFIG --connect tls/HOST:PORT --robots r3,r4 --certs DIR --run-id ID`` starts one
controller per robot, each its own OS process and a zenoh client of the router of ``fleet run --listen
tls/... --remote-robots r3,r4`` on another machine, over mutual TLS with the certificate of its own
identity (``DIR/controller-r3.pem`` and ``.key``, :mod:`fleet.tools.access.certs`). As with the launcher, the
certificate's paths reach each child through a 0600 file named by ``FLEET_ZENOH_CREDENTIALS``, never its
command line.

Before starting anything it asks the router, as the first robot's identity, whether that run's launcher
is live and whether these robots are already there (one line and exit 2 if not). It then supervises the
controllers as the launcher does (own process groups, logs in ``logs/<run_id>/controller-<id>.log``, a
Ctrl-C stops them all) and exits with them: 0 when each finished the run, 1 when one failed.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

from fleet.bus import BusError, ZenohBus
from fleet.config import ConfigError, load_config
from fleet.keys import Keys, controller_name, valid_chunk
from fleet.proc import EXIT_CONFIG, EXIT_FAILED, EXIT_OK, python_module, run_env
from fleet.tools.access.names import LAUNCHER
from fleet.tools.run.children import POLL_S, STOP_GRACE_S, Child, describe_status

PROBE_S = 2.0  # how long to ask the router for the run's launcher and these robots


class Joiner:
    def __init__(
        self, config: Path, robots: list[str], connect: str, certs: Path, run_id: str, log_dir: Path
    ):
        self.config = config.resolve()
        self.robots = robots
        self.connect = connect
        self.certs = certs
        self.run_id = run_id
        self.keys = Keys(run_id)
        self.log_dir = log_dir
        self.children: list[Child] = []
        self.interrupted = False

    def say(self, text: str) -> None:
        print(f"join: {text}", file=sys.stderr, flush=True)

    def _on_signal(self, _signum: int, _frame: object) -> None:
        self.interrupted = True

    def probe(self, creds) -> str | None:
        """None when the run's launcher is live and none of these robots is; else the one-line reason."""
        with ZenohBus(self.connect, credentials=creds.of(controller_name(self.robots[0]))) as bus:
            live = bus.alive_now(self.keys.alive_all(), timeout_s=PROBE_S)
        if self.keys.alive_of(LAUNCHER) not in live:
            return (
                f"--run-id {self.run_id}: no fleet run with this run id at {self.connect}; start it first "
                "(fleet run ... --remote-robots ...) and give the run id it printed"
            )
        there = [r for r in self.robots if self.keys.alive_of(controller_name(r)) in live]
        if there:
            return f"--robots: {', '.join(there)} already joined run {self.run_id}; leave them out"
        return None

    def run(self) -> int:
        from fleet.tools.access.security import RunCredentials

        names = [controller_name(r) for r in self.robots]
        old_int = signal.signal(signal.SIGINT, self._on_signal)
        old_term = signal.signal(signal.SIGTERM, self._on_signal)
        try:
            with RunCredentials(self.run_id, names, certs=self.certs) as creds:
                why = self.probe(creds)
                if why is not None:
                    print(why, file=sys.stderr)
                    return EXIT_CONFIG
                folder = self.log_dir / self.run_id
                folder.mkdir(parents=True, exist_ok=True)
                common = ["--config", str(self.config), "--run-id", self.run_id, "--connect", self.connect]
                env = run_env(os.environ)
                for rid, name in zip(self.robots, names, strict=True):
                    argv = [*python_module("controller"), *common, "--robot", rid]
                    child = Child(name, argv, folder / f"controller-{rid}.log")
                    self.children.append(child)
                    child.start(env, creds.secret(name))
                self.say(
                    f"{', '.join(c.name for c in self.children)} started for run {self.run_id} at {self.connect} "
                    f"(logs in {folder})"
                )
                return self.supervise()
        except BusError as exc:
            print(exc, file=sys.stderr)
            return EXIT_CONFIG
        finally:
            self.stop_all()
            for c in self.children:
                c.close()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)

    def supervise(self) -> int:
        from fleet.tools.run.warmup import WarmupWatch

        warmup = WarmupWatch(self.children)  # a cold numba cache: say so, and when it is done
        while True:
            warmup.show(None, self.say, warmup.started and not warmup.compiling)
            if self.interrupted:
                self.say("interrupted; stopping the controllers")
                return 130
            for c in self.children:
                status = c.poll()
                if status is None or c.reported:
                    continue
                c.reported = True
                if status != 0:
                    self.say(f"{c.name} died ({describe_status(status)}); stopping the others")
                    tail = c.tail()
                    if tail:
                        self.say(f"last lines of {c.log_path}:\n{tail}")
                    return EXIT_FAILED
            if all(c.poll() is not None for c in self.children):
                self.say(f"{', '.join(c.name for c in self.children)} finished run {self.run_id}")
                return EXIT_OK
            time.sleep(POLL_S)

    def stop_all(self) -> None:
        for c in self.children:
            c.signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        for c in self.children:
            if c.proc is None or c.poll() is not None:
                continue
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))
            except Exception:
                c.signal(signal.SIGKILL)
                c.proc.wait()


def join_command(config: str, *, connect: str, robots: str, certs: str, run_id: str) -> int:
    """The body of ``fleet join``: returns the exit code."""
    from fleet.tools.access.certs import CertsError, check_folder

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    if not valid_chunk(run_id):
        print(f"--run-id {run_id!r}: use letters, digits, '_', '-' or '.'", file=sys.stderr)
        return EXIT_CONFIG
    ids = [r for r in robots.split(",") if r]
    unknown = [r for r in ids if r not in cfg.robot_ids]
    if not ids or unknown or len(set(ids)) != len(ids):
        print(
            f"--robots {robots}: give distinct robot ids of the config ({', '.join(cfg.robot_ids)}), comma separated",
            file=sys.stderr,
        )
        return EXIT_CONFIG
    if not connect.startswith("tls/"):
        print(f"--connect {connect}: a joiner reaches the run over TLS; write tls/HOST:PORT", file=sys.stderr)
        return EXIT_CONFIG
    try:
        folder = check_folder(certs, [controller_name(r) for r in ids])
    except CertsError as exc:
        print(exc, file=sys.stderr)
        return EXIT_CONFIG
    return Joiner(Path(config), ids, connect, folder, run_id, Path(cfg.logging.dir)).run()
