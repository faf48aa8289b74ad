"""``fleet experiment FILE``: the paper's experiments as paired trials of real fleets, and their report.

An experiment file (``experiments/*.yaml``) names a base config and a matrix of conditions over any
config field; the runner expands it into trials, runs every trial as a real fleet (own run id, own
router, access control and credentials, every process's node built afresh), reads the trial's rows from
the metadata the recorder wrote (:mod:`fleet.tools.observe.metrics`, never re-reading the log), and writes
``trials.jsonl`` as trials finish, then the report (:func:`fleet.tools.experiments.report.write_report`).

Each local worker keeps one reusable fleet (:class:`FleetPool`, :mod:`fleet.tools.run.pool`): its processes
run the worker's trials one after another, so a trial starts in a fraction of a second instead of the
seconds every process spends importing numpy, numba and zenoh. The rows are the same as a fresh
fleet's (``tests/test_pool.py`` compares wire digests); ``--fresh-fleets`` runs every trial as ``fleet
run`` in a process of its own instead, and so do the trials on a dask cluster, each task carrying its
resolved config and map (:mod:`fleet.tools.experiments.cluster`).

The file::

    name: b1                                  # the report's experiment name
    title: "B1: effect of sharing"            # optional
    source: "Section 5.3"                     # optional: where in the paper
    base: ../configs/b1_office.yaml           # the base config, relative to this file
    set: {sim.duration_s: 300}                # overrides for every trial (config paths, as --set)
    conditions:                               # the matrix: every combination is one condition
      comms.mode: [none, pose, particles]     # any config path; `robots: [1, 2]` = the first k robots
    exclude: []                               # optional: condition ids left out of the matrix, e.g.
                                              # [1/none] where 1/pose is the same run (one robot)
    trials: 10                                # trial i runs with seed seed_base + i in every condition
    seed_base: 1                              # (paired: the same target start and path everywhere)
    stop: duration                            # duration | first_observation | map_cleared | all_seen
    metrics: [first_seen_s, unobserved_s]     # optional: what the report shows (default: all)
    comparisons: [...]                        # the report spec's comparisons (fleet.tools.experiments.report)
    tables: {id: {title: ..}}                 # optional: titles of comparison tables the paper does not have
    figures: [...]                            # the report spec's figures

A condition's id is its values joined by ``/`` in the matrix's order (``pose``, ``4/none``), which is
how comparisons name them. The number of robots (``robots: k``) is the config's ``sim.team_size``:
the first k robots of the base config's list run, and the target's random start is judged against all
of them, so trial i has the same target start in every team size.

A trial is **valid** when its fleet exited 0 (or 3, a run that lost a robot, when its condition
kills a controller under ``sim.on_controller_failure: continue``: the loss is the condition) and no
robot missed a command; the report lists the others and leaves them out of every statistic. ``--resume`` skips trials already in ``trials.jsonl``;
``--keep-logs`` keeps each trial's MCAP under ``OUT/logs``. Trials run ``--workers`` at a time on this
machine, or as tasks on a dask.distributed cluster (``--cluster tcp://HOST:PORT``): the same trial
function either way, so the rows are the same.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from fleet.config import ConfigError, did_you_mean, load_config, read_yaml
from fleet.proc import EXIT_CONFIG, EXIT_DEGRADED, EXIT_FAILED, EXIT_OK, child_env, python_module

STOP_RULES = ("duration", "first_observation", "map_cleared", "all_seen")
KEYS = (
    "name",
    "title",
    "source",
    "base",
    "set",
    "conditions",
    "exclude",
    "trials",
    "seed_base",
    "stop",
    "metrics",
    "comparisons",
    "tables",
    "figures",
)
EXIT_INTERRUPTED = 130  # a trial's fleet stopped by Ctrl-C (the launcher's code for it)
TRIAL_TIMEOUT_S = 3600.0  # a watchdog on one trial's fleet, far beyond any trial's wall time


class ExperimentError(ValueError):
    """One line naming the experiment file, the field and the fix."""


@dataclass(frozen=True)
class Condition:
    id: str
    params: dict[str, Any]  # config path -> value
    loses_robots: bool = False  # its config kills a controller with sim.on_controller_failure: continue


@dataclass(frozen=True)
class Trial:
    """One fleet run: a condition, a trial index and its seed, and the overrides that make it."""

    experiment: str
    condition: Condition
    index: int
    seed: int
    overrides: tuple[str, ...]

    @property
    def key(self) -> str:
        return f"{self.condition.id}#{self.index}"

    @property
    def run_id(self) -> str:
        cond = "".join(ch if ch.isalnum() or ch in "_-." else "-" for ch in self.condition.id)
        return f"{self.experiment}-{cond}-t{self.index}"


@dataclass
class Experiment:
    path: Path
    name: str
    base: Path
    conditions: list[Condition]
    trials: int
    seed_base: int
    stop: str
    overrides: tuple[str, ...]
    spec: dict[str, Any] = field(default_factory=dict)

    def expand(self, trials: int | None = None) -> list[Trial]:
        """Every trial, trial index by trial index (trial 0 of every condition, then trial 1, ...), so an
        experiment stopped early holds complete pairs; trial i has seed ``seed_base + i`` in every condition."""
        n = self.trials if trials is None else trials
        out = []
        for i in range(n):
            for cond in self.conditions:
                seed = self.seed_base + i
                sets = [*self.overrides, f"sim.seed={seed}", f"sim.stop_when={self.stop}"]
                sets += [_override(k, v) for k, v in cond.params.items()]
                out.append(Trial(self.name, cond, i, seed, tuple(sets)))
        return out


def _override(path: str, value: Any) -> str:
    if path == "robots":
        return f"sim.team_size={int(value)}"
    return f"{path}={json.dumps(value)}"


def load_experiment(path: str | Path) -> Experiment:
    """Read and check an experiment file; :class:`ExperimentError` (one line) on anything wrong.

    Every condition's config is loaded with its overrides, so a bad path or value in the matrix is
    found here, before any trial runs.
    """
    p = Path(path)

    def bad(fld: str, problem: str) -> ExperimentError:
        return ExperimentError(f"{p}: {fld}: {problem}")

    try:
        text = p.read_text()
    except OSError as exc:
        raise ExperimentError(
            f"{p}: cannot read it ({exc.strerror}); give an experiment file, e.g. experiments/b1.yaml"
        ) from None
    try:
        data = read_yaml(text, p)
    except ConfigError as exc:
        raise ExperimentError(str(exc)) from None
    if not isinstance(data, dict):
        raise bad("(top)", "expected a mapping of name, base, conditions, trials, ...")
    for key in data:
        if key not in KEYS:
            raise bad(str(key), f"unknown key; {did_you_mean(str(key), KEYS)}")
    for key in ("name", "base", "conditions", "trials"):
        if key not in data:
            raise bad(key, "missing; every experiment names it")
    name = data["name"]
    if not isinstance(name, str) or not name or not all(ch.isalnum() or ch in "_-." for ch in name):
        raise bad("name", f"{name!r}: use letters, digits, '_', '-' or '.'")
    base = (p.parent / str(data["base"])).resolve()
    if not base.is_file():
        raise bad("base", f"{data['base']} does not exist (paths are relative to the experiment file)")
    trials = data["trials"]
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
        raise bad("trials", f"{trials!r}: write a whole number of trials, at least 1")
    seed_base = data.get("seed_base", 1)
    if not isinstance(seed_base, int) or isinstance(seed_base, bool) or seed_base < 0:
        raise bad("seed_base", f"{seed_base!r}: write a whole number, at least 0")
    stop = data.get("stop", "duration")
    if stop not in STOP_RULES:
        raise bad("stop", f"{stop!r} is no stop rule; write one of {', '.join(STOP_RULES)}")
    sets = data.get("set", {}) or {}
    if not isinstance(sets, dict):
        raise bad("set", "expected a mapping of config path: value")
    overrides = tuple(_override(str(k), v) for k, v in sets.items())
    matrix = data["conditions"]
    if not isinstance(matrix, dict) or not matrix:
        raise bad("conditions", "expected a mapping of config path: [values], e.g. comms.mode: [none, pose]")
    for k, values in matrix.items():
        if not isinstance(values, list) or not values:
            raise bad(f"conditions.{k}", "expected a list of values, e.g. [none, pose]")
    fields = list(matrix)
    conditions = [
        Condition("/".join(str(v) for v in combo), dict(zip(fields, combo, strict=True)))
        for combo in product(*(matrix[k] for k in fields))
    ]
    exclude = data.get("exclude", []) or []
    if not isinstance(exclude, list):
        raise bad("exclude", "expected a list of condition ids, e.g. [1/none]")
    matrix_ids = [c.id for c in conditions]
    for i, cid in enumerate(exclude):
        if str(cid) not in matrix_ids:
            names = ", ".join(matrix_ids)
            raise bad(f"exclude[{i}]", f"{cid!r} is no condition of the matrix; its conditions are {names}")
    excluded = {str(cid) for cid in exclude}
    conditions = [c for c in conditions if c.id not in excluded]
    if not conditions:
        raise bad("exclude", "excludes every condition of the matrix; leave at least one")
    checked = []
    for cond in conditions:
        sets_c = [*overrides, f"sim.stop_when={stop}", *(_override(k, v) for k, v in cond.params.items())]
        try:
            cfg = load_config(base, sets_c)
        except ConfigError as exc:
            raise ExperimentError(f"{p}: conditions ({cond.id}): {exc}") from None
        loses = cfg.sim.on_controller_failure == "continue" and any(
            f.action == "kill" and f.process.startswith("controller/") for f in cfg.faults.processes
        )
        checked.append(dataclasses.replace(cond, loses_robots=loses))
    conditions = checked
    spec: dict[str, Any] = {"name": name}
    for key in ("title", "source", "metrics", "comparisons", "tables", "figures"):
        if key in data:
            spec[key] = data[key]
    ids = {c.id for c in conditions}
    for i, comp in enumerate(spec.get("comparisons", []) or []):
        for side in ("a", "b"):
            if str(comp.get(side)) not in ids:
                raise bad(
                    f"comparisons[{i}].{side}",
                    f"{comp.get(side)!r} is no condition; the conditions are {', '.join(sorted(ids))}",
                )
    spec["conditions"] = {c.id: c.id for c in conditions}
    return Experiment(p, name, base, conditions, trials, seed_base, str(stop), overrides, spec)


# --------------------------------------------------------------------------------------------------
# one trial


_RUNNING: set[subprocess.Popen[bytes]] = set()
_RUNNING_LOCK = threading.Lock()


class FleetPool:
    """One worker's reusable fleet (:mod:`fleet.tools.run.pool`): its trials run one after another on the
    same processes, so only the first pays for start-up. Started on the first trial, and again after
    one that took it down; :meth:`close` ends it and its processes."""

    def __init__(self, python: str = sys.executable) -> None:
        self.python = python
        self.proc: subprocess.Popen[bytes] | None = None
        self.folder: Path | None = None
        self.stderr: Any = None

    def _start(self) -> subprocess.Popen[bytes]:
        self.close()
        self.folder = Path(tempfile.mkdtemp(prefix="fleet-pool-"))
        self.stderr = (self.folder / "pool.log").open("ab")
        self.proc = subprocess.Popen(
            [*python_module("fleet.tools.run.pool_server", self.python), "--log-dir", str(self.folder)],
            env=child_env(os.environ),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
            start_new_session=True,
        )
        return self.proc

    def run(self, base: str, sets: Sequence[str], run_id: str, timeout_s: float) -> tuple[int, str]:
        """One trial: ``fleet run``'s exit code for it and, for a failed one, why."""
        import select

        proc = self.proc if self.proc is not None and self.proc.poll() is None else self._start()
        assert proc.stdin is not None and proc.stdout is not None
        with _RUNNING_LOCK:
            _RUNNING.add(proc)
        try:
            line = json.dumps({"config": base, "sets": list(sets), "run_id": run_id}) + "\n"
            try:
                proc.stdin.write(line.encode())
                proc.stdin.flush()
            except BrokenPipeError:
                pass
            ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
            if not ready:
                os.killpg(proc.pid, signal.SIGINT)  # the trial stops and is answered for; the pool ends
            answer = proc.stdout.readline()
            if not ready:  # the fleet failed (a watchdog ended it): not an interruption to run again
                return EXIT_FAILED, f"the trial did not finish within {timeout_s:g} s"
        finally:
            with _RUNNING_LOCK:
                _RUNNING.discard(proc)
        try:
            reply = json.loads(answer)
            return int(reply["code"]), str(reply.get("why") or "")
        except (ValueError, KeyError, TypeError):
            status = proc.wait()
            log = self.folder / "pool.log" if self.folder is not None else "its log"
            self.proc = None
            return EXIT_FAILED, f"the trial pool exited (exit status {status}); see {log}"

    def close(self) -> None:
        proc, self.proc = self.proc, None
        if proc is not None:
            with contextlib.suppress(OSError):
                if proc.stdin is not None:
                    proc.stdin.close()
            from fleet.tools.run.pool import end_process

            end_process(proc, (60.0, signal.SIGKILL))
            if proc.stdout is not None:
                proc.stdout.close()
        if self.stderr is not None:
            self.stderr.close()
            self.stderr = None
        if self.folder is not None:
            with contextlib.suppress(OSError):  # a process that had to be signalled to end is worth a line
                for line in (self.folder / "pool.log").read_text(errors="replace").splitlines():
                    if line.startswith("pool: ") or " did not stop within " in line:
                        print(line, file=sys.stderr, flush=True)
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None


def run_trial(
    trial: Trial,
    base: str,
    log_dir: str | None,
    python: str = sys.executable,
    pool: FleetPool | None = None,
) -> list[dict[str, Any]]:
    """Run one trial as a real fleet and return its rows (one per robot and the team).

    The same function runs here and on a dask worker. ``log_dir`` keeps the trial's MCAP and process
    logs there; None puts them in a temporary folder removed afterwards. With ``pool`` the trial runs on
    that reusable fleet's processes, else as ``fleet run`` in a process of its own; the rows are the same.
    """
    from fleet.tools.formats.runmeta import METRICS_METADATA, read_metadata

    folder = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="fleet-trial-"))
    folder.mkdir(parents=True, exist_ok=True)
    sets = (*trial.overrides, f"logging.dir={json.dumps(str(folder))}")
    t0 = time.monotonic()
    if pool is not None:
        code, why = pool.run(base, sets, trial.run_id, TRIAL_TIMEOUT_S)
    else:
        code, why = _fresh_fleet(trial, base, sets, python)
    wall_s = time.monotonic() - t0
    mcap = folder / f"{trial.run_id}.mcap"
    stored = read_metadata(mcap, METRICS_METADATA) if mcap.exists() else None
    try:
        rows = json.loads(stored["json"]) if stored is not None else []
        base_row = {
            "experiment": trial.experiment,
            "condition": trial.condition.id,
            "params": trial.condition.params,
            "trial": trial.index,
            "seed": trial.seed,
            "wall_s": wall_s,
            "exit_code": code,
        }
        # a run that lost the robots its condition kills on purpose finished as planned (exit 3)
        finished = code == EXIT_OK or (code == EXIT_DEGRADED and trial.condition.loses_robots)
        why = "" if finished else (why or "?")
        if not rows:
            return [
                {
                    **base_row,
                    "robot": "team",
                    "valid": False,
                    "why": why or "no metrics in the log",
                    "limit_s": 0.0,
                }
            ]
        return [
            {**base_row, **r, "valid": finished and int(r["missed_commands"]) == 0, "why": why} for r in rows
        ]
    finally:
        if log_dir is None:
            shutil.rmtree(folder, ignore_errors=True)


def _fresh_fleet(trial: Trial, base: str, sets: Sequence[str], python: str) -> tuple[int, str]:
    """``fleet run`` for one trial in a process of its own: its exit code and its last line on stderr."""
    argv = [*python_module("fleet.tools", python), "run", base, "--run-id", trial.run_id, "--no-progress"]
    for s in sets:
        argv += ["--set", s]
    proc = subprocess.Popen(
        argv,
        env=child_env(os.environ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    with _RUNNING_LOCK:
        _RUNNING.add(proc)
    try:
        _out, err = proc.communicate(timeout=TRIAL_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        _out, err = proc.communicate()
    finally:
        with _RUNNING_LOCK:
            _RUNNING.discard(proc)
    return proc.returncode, (err.decode(errors="replace").strip().splitlines() or ["?"])[-1]


def stop_running_trials() -> None:
    """Ctrl-C: stop every trial's fleet (each launcher stops its own processes) and wait for them."""
    with _RUNNING_LOCK:
        procs = list(_RUNNING)
    for proc in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)


# --------------------------------------------------------------------------------------------------
# the experiment


def read_results(path: Path) -> list[dict[str, Any]]:
    """The rows of ``trials.jsonl`` (a trial's rows are one line); a torn last line is ignored."""
    rows: list[dict[str, Any]] = []
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        with contextlib.suppress(json.JSONDecodeError):
            rows.extend(json.loads(line))
    return rows


def default_workers() -> int:
    """Trials at once: one per core (lockstep never misses a command however loaded the machine is)."""
    return max(1, os.cpu_count() or 1)


def _local(
    trials: Sequence[Trial], base: str, logs: str | None, workers: int, reuse: bool = True
) -> Iterator[list[dict[str, Any]]]:
    """The trials ``workers`` at a time; with ``reuse`` each worker thread keeps one :class:`FleetPool`
    (a reusable fleet) for all its trials, else every trial is a fresh ``fleet run``."""
    local = threading.local()
    fleets: list[FleetPool] = []
    lock = threading.Lock()

    def one(t: Trial) -> list[dict[str, Any]]:
        if not reuse:
            return run_trial(t, base, _trial_logs(logs, t))
        fleet = getattr(local, "fleet", None)
        if fleet is None:
            fleet = local.fleet = FleetPool()
            with lock:
                fleets.append(fleet)
        return run_trial(t, base, _trial_logs(logs, t), pool=fleet)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending: set[Future[list[dict[str, Any]]]] = set()
        queue = list(trials)
        try:
            while queue or pending:
                while queue and len(pending) < workers:
                    t = queue.pop(0)
                    pending.add(pool.submit(one, t))
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield f.result()
        except BaseException:
            queue.clear()
            stop_running_trials()
            raise
        finally:
            for fleet in fleets:
                fleet.close()


def _trial_logs(logs: str | None, trial: Trial) -> str | None:
    return None if logs is None else str(Path(logs) / trial.run_id)


def run_experiment(
    path: str | Path,
    *,
    trials: int | None = None,
    workers: int | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    keep_logs: bool = False,
    cluster: str | None = None,
    progress: bool = True,
    err: Any = None,
    reuse: bool = True,
) -> int:
    """The body of ``fleet experiment``: returns the exit code."""
    from fleet.tools.experiments.report import report_progress, write_report

    err = err if err is not None else sys.stderr
    try:
        exp = load_experiment(path)
    except ExperimentError as exc:
        print(exc, file=err)
        return EXIT_CONFIG
    if trials is not None and trials < 1:
        print(f"--trials {trials}: at least 1", file=err)
        return EXIT_CONFIG
    if workers is not None and workers < 1:
        print(f"--workers {workers}: at least 1", file=err)
        return EXIT_CONFIG
    if resume and out is None:
        print("--resume needs --out DIR: the report folder whose trials to keep", file=err)
        return EXIT_CONFIG
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out_dir = Path(out) if out is not None else Path("reports") / f"{exp.name}-{stamp}"
    out_dir.mkdir(parents=True, exist_ok=True)
    results = out_dir / "trials.jsonl"
    rows = read_results(results) if resume else []
    if not resume and results.exists():
        results.unlink()
    rows = [r for r in rows if r.get("exit_code") != EXIT_INTERRUPTED]  # broken by an interruption: again
    done = {f"{r['condition']}#{r['trial']}" for r in rows}
    todo = [t for t in exp.expand(trials) if t.key not in done]
    logs = str((out_dir / "logs").resolve()) if keep_logs else None
    k = workers or default_workers()
    where = f"on the cluster at {cluster}" if cluster else f"{k} at a time"
    print(
        f"experiment {exp.name}: {len(exp.conditions)} conditions x {trials or exp.trials} trials; "
        f"{len(todo)} to run ({len(done)} already in {results}), {where}",
        file=err,
        flush=True,
    )
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="trial", file=err, dynamic_ncols=True, desc=exp.name)
    if cluster:
        from fleet.tools.experiments.cluster import run_on_cluster

        def say(text: str) -> None:
            if bar is None:
                print(text, file=err, flush=True)
            else:
                bar.write(text, file=err)

        source = run_on_cluster(todo, str(exp.base), logs, cluster, say, run_trial, _trial_logs)
    else:
        source = _local(todo, str(exp.base), logs, k, reuse)
    try:
        with results.open("a") as f:
            for trial_rows in source:
                if any(r.get("exit_code") == EXIT_INTERRUPTED for r in trial_rows):
                    continue  # a trial the interruption broke is abandoned, not recorded: --resume runs it
                f.write(json.dumps(trial_rows, sort_keys=True) + "\n")
                f.flush()
                rows.extend(trial_rows)
                if bar is not None:
                    bar.update(1)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        print(
            f"\nexperiment {exp.name}: interrupted; the finished trials are in {results} (--resume)", file=err
        )
        return 130
    finally:
        if bar is not None:
            bar.close()
    steps = report_progress(exp.name, progress, err)
    report = write_report(rows, exp.spec, out_dir, np.random.default_rng(exp.seed_base), steps)
    invalid = {(r["condition"], r["trial"]) for r in rows if not r.get("valid", False)}
    print(f"experiment {exp.name}: report {report.report_md} ({len(invalid)} invalid trials)", file=err)
    return EXIT_OK if not invalid else EXIT_FAILED
