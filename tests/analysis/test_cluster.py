"""The evaluation sweeps on a Dask cluster (a LocalCluster in this process): the same
numbers as local joblib, the scheduler from the environment, errors in one line."""

import json
import sys

import pytest
from distributed import LocalCluster

from analysis import ForestConfig, LSTMConfig, combos, load_data, sensor_set
from analysis.ablation_study import ablation
from rig_suite.cli import main
from tests.analysis.test_analysis import dataset_dir  # noqa: F401  (the module's fixture)

FAST = ForestConfig(n_estimators=8, stride=3, seed=3)
TINY_LSTM = LSTMConfig(hidden=8, epochs=1, subsample=8, batch=128, seed=2, device="cpu")
TIMINGS = {"fit_seconds", "seconds", "timing", "scheduler"}


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as c:
        yield c.scheduler_address


@pytest.fixture(scope="module")
def data(dataset_dir):  # noqa: F811
    return load_data(dataset_dir)


def numbers(obj):
    """Everything but the timings, with arrays as lists."""
    if isinstance(obj, dict):
        return {k: numbers(v) for k, v in obj.items() if k not in TIMINGS}
    if isinstance(obj, list | tuple):
        return [numbers(v) for v in obj]
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def test_combos_on_the_cluster_give_the_local_numbers(data, cluster):
    sets = tuple(sensor_set(s) for s in ("imu+ir", "imu+tension+camera_com"))
    configs = {"rf": FAST, "lstm": TINY_LSTM}
    local = combos(data, configs, sets, jobs=1)
    remote = combos(data, configs, sets, jobs=2, scheduler=cluster)
    assert remote["timing"]["scheduler"] == cluster
    assert numbers(remote) == numbers(local)
    assert set(remote["results"]["imu+ir"]) == {"rf", "lstm"}


def test_ablation_folds_on_the_cluster_give_the_local_numbers(data, cluster):
    sets = (sensor_set("imu"), sensor_set("tension"))
    local = ablation(data, {"rf": FAST}, sets, folds=2, seed=1, jobs=1)
    remote = ablation(data, {"rf": FAST}, sets, folds=2, seed=1, scheduler=cluster)
    assert numbers(remote) == numbers(local)
    assert remote["split"] == "cross-validation"


def test_the_command_takes_the_scheduler_from_the_environment(
    tmp_path, dataset_dir, cluster, monkeypatch, capsys  # noqa: F811
):
    args = ["analyze", "combos", "--dataset", str(dataset_dir), "--sensors", "imu+tactile"]
    args += ["--model", "rf", "--trees", "4", "--trials", "1"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path / "local")]) == 0
    monkeypatch.setenv("RIG_DASK_SCHEDULER", cluster)
    assert main([*args, "--out", str(tmp_path / "cluster")]) == 0
    assert f"fits on the Dask cluster at {cluster} ($RIG_DASK_SCHEDULER)" in capsys.readouterr().out
    local, remote = (
        json.loads((tmp_path / d / "results.json").read_text()) for d in ("local", "cluster")
    )
    assert remote["timing"]["scheduler"] == cluster
    assert numbers(remote) == numbers(local)


def test_no_scheduler_there_is_one_line(tmp_path, dataset_dir, monkeypatch, capsys):  # noqa: F811
    monkeypatch.setattr("rig.cluster.CONNECT_TIMEOUT_S", 0.5)
    args = ["analyze", "ablation", "--dataset", str(dataset_dir), "--model", "rf"]
    args += ["--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "a")]
    assert main(args) == 2
    out = capsys.readouterr().out
    assert "no Dask scheduler answers at tcp://127.0.0.1:9" in out
    assert len(out.strip().splitlines()) == 2  # the line naming the cluster, then the error


def test_without_dask_the_error_names_the_extra(tmp_path, dataset_dir, monkeypatch, capsys):  # noqa: F811
    monkeypatch.setitem(sys.modules, "dask.distributed", None)  # as if not installed
    args = ["analyze", "combos", "--dataset", str(dataset_dir), "--model", "rf"]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:8786", "--out", str(tmp_path / "c")]) == 2
    out = capsys.readouterr().out
    assert "pip install -e '.[cluster]'" in out and len(out.strip().splitlines()) == 1
