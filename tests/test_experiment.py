"""fleet experiment: a tiny experiment through the CLI, resume, the dask path, bad files.

Every trial is a real fleet (own run id, router and processes) on the demo map, 5 s of sim time.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.tools.experiments.runner import FleetPool, Trial, load_experiment, read_results, run_trial

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"

pytestmark = pytest.mark.integration
DASK_WORKER = (sys.executable, "-m", "distributed.cli.dask_worker")  # `dask worker`, as a site starts one


def write_experiment(folder: Path, *, trials: int = 2, extra: str = "", base: Path = DEMO) -> Path:
    path = folder / "tiny.yaml"
    path.write_text(
        f"""
name: tiny
base: {base}
set: {{sim.duration_s: 5, controller.particles: 300, controller.force_subset: 60}}
conditions:
  comms.mode: [none, pose]
trials: {trials}
stop: duration
metrics: [first_seen_s, unobserved_s]
comparisons:
  - {{table: table1, label: "pose", metric: first_seen_s, a: none, b: pose, test: paired_t, per: robot}}
{extra}
"""
    )
    return path


def fleet(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fleet.tools", *args], capture_output=True, text=True, timeout=600, cwd=ROOT
    )


def without_wall(rows):
    return sorted(
        (json.dumps({k: v for k, v in r.items() if k != "wall_s"}, sort_keys=True) for r in rows),
    )


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("exp")
    exp = write_experiment(tmp)
    out = tmp / "out"
    proc = fleet("experiment", str(exp), "--out", str(out), "--workers", "2", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return exp, out, proc


def test_a_tiny_experiment_writes_every_output(tiny):
    _exp, out, proc = tiny
    assert "4 to run" in proc.stderr
    for name in ("trials.jsonl", "trials.csv", "report.md", "tiny_first_seen_s.png"):
        assert (out / name).stat().st_size > 0, name
    rows = read_results(out / "trials.jsonl")
    assert len(rows) == 2 * 2 * 3  # conditions x trials x (r1, r2, team)
    assert {(r["condition"], r["trial"], r["seed"]) for r in rows} == {
        (c, i, 1 + i) for c in ("none", "pose") for i in (0, 1)
    }
    assert all(r["valid"] and r["limit_s"] == 5.0 and r["missed_commands"] == 0 for r in rows)


def test_the_reports_numbers_are_the_trial_rows(tiny):
    _exp, out, _proc = tiny
    rows = read_results(out / "trials.jsonl")
    with (out / "trials.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == len(rows)
    by_key = {(r["condition"], int(r["trial"]), r["robot"]): r for r in table}
    for r in rows:
        row = by_key[(r["condition"], r["trial"], r["robot"])]
        assert (
            float(row["first_seen_s"]) == r["first_seen_s"]
            and float(row["unobserved_s"]) == r["unobserved_s"]
        )
    report = (out / "report.md").read_text()
    for cond in ("none", "pose"):
        values = [r["first_seen_s"] for r in rows if r["condition"] == cond and r["robot"] != "team"]
        assert f"{sum(values) / len(values):.1f}" in report


def test_resume_runs_only_the_missing_trials(tiny, tmp_path):
    exp, out, _proc = tiny
    again = tmp_path / "again"
    again.mkdir()
    lines = (out / "trials.jsonl").read_text().splitlines()  # one trial a line
    kept = [
        line for line in lines if {(r["condition"], r["trial"]) for r in json.loads(line)} != {("pose", 1)}
    ]
    assert len(kept) == 3  # pose#1 is the trial to run again
    (again / "trials.jsonl").write_text("\n".join(kept) + "\n")
    proc = fleet("experiment", str(exp), "--out", str(again), "--resume", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert "1 to run (3 already in" in proc.stderr
    rows = read_results(again / "trials.jsonl")
    assert sorted({(r["condition"], r["trial"]) for r in rows}) == [
        (c, i) for c in ("none", "pose") for i in range(2)
    ]
    again_pose1 = [r for r in rows if r["condition"] == "pose" and r["trial"] == 1]
    local_pose1 = [
        r for r in read_results(out / "trials.jsonl") if r["condition"] == "pose" and r["trial"] == 1
    ]
    assert without_wall(again_pose1) == without_wall(local_pose1)


def test_the_dask_path_gives_the_local_rows(tiny, tmp_path):
    from distributed import LocalCluster

    exp, out, _proc = tiny
    local = [r for r in read_results(out / "trials.jsonl") if r["condition"] == "pose" and r["trial"] == 0]
    pose_only = tmp_path / "tiny.yaml"  # the same experiment, its pose trials alone
    pose_only.write_text(
        exp.read_text().replace("a: none, b: pose", "a: pose, b: pose") + "exclude: [none]\n"
    )
    err = io.StringIO()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        from fleet.tools.experiments.runner import run_experiment

        code = run_experiment(
            pose_only,
            trials=1,
            out=tmp_path / "d",
            cluster=cluster.scheduler_address,
            progress=False,
            err=err,
        )
        link = cluster.dashboard_link
    assert code == 0, err.getvalue()
    port = link.rsplit(":", 1)[1]  # an in-process scheduler's host is localhost to its client
    said = f"cluster {cluster.scheduler_address}: 1 worker; dashboard http://localhost:{port}"
    assert said in err.getvalue().splitlines(), err.getvalue()
    remote = [
        r
        for r in read_results(tmp_path / "d" / "trials.jsonl")
        if r["condition"] == "pose" and r["trial"] == 0
    ]
    assert without_wall(remote) == without_wall(local)


def test_a_worker_in_another_folder_needs_none_of_the_submitters_files(tiny, tmp_path):
    """A task carries its resolved config and map: the experiment's files are gone from the submitter's
    folder before a worker started in another folder runs it, and the rows are the local run's."""
    from distributed import Client, LocalCluster

    from fleet.config import load_config
    from fleet.proc import child_env
    from fleet.tools.experiments.cluster import run_shipped, ship

    _exp, out, _proc = tiny
    mine = tmp_path / "submitter"
    shutil.copytree(DEMO.parent, mine, ignore=shutil.ignore_patterns("b*"))  # demo.yaml, maps/a1_figure8.*
    e = load_experiment(write_experiment(mine, base=mine / "demo.yaml"))
    (trial,) = [t for t in e.expand() if t.key == "pose#1"]
    shipped = ship(load_config(e.base, trial.overrides))
    mine.rename(tmp_path / "gone")
    elsewhere = tmp_path / "worker"
    elsewhere.mkdir()
    with (
        # a scheduler on loopback TCP (not in-process), which a worker process can reach
        LocalCluster(
            n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", dashboard_address=None
        ) as cluster,
        (tmp_path / "worker.log").open("wb") as log,
    ):
        worker = subprocess.Popen(
            [*DASK_WORKER, cluster.scheduler_address, "--nthreads", "1", "--no-nanny", "--no-dashboard"],
            cwd=elsewhere,
            env=child_env(os.environ),
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        try:
            with Client(cluster.scheduler_address) as client:
                try:
                    client.wait_for_workers(1, timeout=120)
                except TimeoutError:
                    pytest.fail(f"no worker: {(tmp_path / 'worker.log').read_text()[-3000:]}")
                folders = set(client.run(os.getcwd).values())
                rows = client.submit(run_shipped, trial, shipped, None, run_trial, pure=False).result(
                    timeout=600
                )
        finally:
            worker.terminate()
            worker.wait(60)
    assert folders == {str(elsewhere)}
    local = [r for r in read_results(out / "trials.jsonl") if r["condition"] == "pose" and r["trial"] == 1]
    assert len(rows) == 3 and without_wall(rows) == without_wall(local)


def test_a_trial_is_the_same_run_whoever_runs_it(tiny, tmp_path):
    """run_trial alone (as a dask worker calls it) gives the rows the CLI wrote."""
    exp, out, _proc = tiny
    e = load_experiment(exp)
    (trial,) = [t for t in e.expand() if t.key == "none#0"]
    assert isinstance(trial, Trial)
    rows = run_trial(trial, str(e.base), None)
    local = [r for r in read_results(out / "trials.jsonl") if r["condition"] == "none" and r["trial"] == 0]
    assert without_wall(rows) == without_wall(local)


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        ("stpo: duration\n", "stpo: unknown key; did you mean 'stop'?"),
        ("", None),
    ],
)
def test_a_bad_experiment_file_is_one_line_and_exit_2(tmp_path, extra, says):
    path = write_experiment(tmp_path, extra=extra)
    if says is None:  # a condition over a config path that does not exist
        path.write_text(path.read_text().replace("comms.mode: [none, pose]", "comms.mood: [none, pose]"))
        says = "did you mean"
    import io

    from fleet.tools.experiments.runner import run_experiment

    err = io.StringIO()
    assert run_experiment(path, out=tmp_path / "out", progress=False, err=err) == 2
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{path}: ") and says in lines[0], err.getvalue()
    assert not (tmp_path / "out").exists()


def test_a_planned_loss_is_a_valid_trial_and_an_unplanned_one_is_not(tmp_path):
    """A condition that kills a controller under ``continue`` expects the launcher's exit 3 (the run
    finished without that robot); under ``stop`` the same kill fails the run, and the trial is invalid."""
    path = tmp_path / "loss.yaml"
    path.write_text(
        f"""
name: loss
base: {DEMO}
set:
  sim.duration_s: 3
  controller.particles: 300
  controller.force_subset: 60
  faults.processes: [{{process: controller/r2, at_s: 1, action: kill}}]
conditions:
  sim.on_controller_failure: [continue, stop]
trials: 1
stop: duration
"""
    )
    exp = load_experiment(path)
    assert {c.id: c.loses_robots for c in exp.conditions} == {"continue": True, "stop": False}
    by_cond = {}
    pool = FleetPool()  # as fleet experiment runs them: the second trial starts again the process lost
    try:
        for trial in exp.expand():
            rows = run_trial(trial, str(exp.base), None, pool=pool)
            by_cond[trial.condition.id] = {(r["exit_code"], r["valid"]) for r in rows}
    finally:
        pool.close()
    assert by_cond == {"continue": {(3, True)}, "stop": {(1, False)}}


def test_exclude_leaves_conditions_out_of_the_matrix(tmp_path):
    path = write_experiment(tmp_path, extra="exclude: [none]\n")
    path.write_text(path.read_text().replace("a: none, b: pose", "a: pose, b: pose"))
    assert [c.id for c in load_experiment(path).conditions] == ["pose"]


def test_the_paper_b2_has_its_seven_conditions():
    e = load_experiment(ROOT / "experiments" / "b2.yaml")
    ids = [c.id for c in e.conditions]
    assert len(ids) == 7 and "1/none" not in ids and "1/pose" in ids


@pytest.mark.parametrize(
    ("exclude", "says"),
    [
        ("[nope]", "exclude[0]: 'nope' is no condition of the matrix; its conditions are none, pose"),
        ("[none, pose]", "exclude: excludes every condition of the matrix"),
        ("none", "exclude: expected a list of condition ids"),
    ],
)
def test_a_bad_exclude_is_one_line(tmp_path, exclude, says):
    from fleet.tools.experiments.runner import ExperimentError

    path = write_experiment(tmp_path, extra=f"exclude: {exclude}\n")
    with pytest.raises(ExperimentError) as info:
        load_experiment(path)
    assert str(info.value).startswith(f"{path}: ") and says in str(info.value), str(info.value)
