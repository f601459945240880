"""`acld sweep` on a Dask scheduler: a real local cluster gives the local table, an
unreachable scheduler is one line, a cluster without workers ends the sweep (split from
``test_sweep.py``)."""

from __future__ import annotations

import json
import time

import pytest

from tests.test_sweep import _cli, _config


@pytest.mark.slow  # signals and clusters: `make test-slow`
def test_dask_local_cluster_gives_the_local_table(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    config = _config(tmp_path)
    args = ["sweep", config, "--vary", "patches.0.start=0,0.08,0.05", "--vary",
            "beam.thickness=0.002,0.0025", "--modes", "3"]
    local = tmp_path / "local.csv"
    assert _cli(args + ["--out", local, "--workers", "1"], capsys)[0] == 0
    remote = tmp_path / "dask.csv"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        code, stdout, err = _cli(args + ["--out", remote, "--scheduler",
                                         cluster.scheduler_address, "--json"], capsys)
    assert code == 0, err
    assert json.loads(stdout)["computed"] == 6
    assert remote.read_bytes() == local.read_bytes()


def test_unreachable_scheduler_is_one_line(tmp_path, capsys):
    pytest.importorskip("distributed")
    code, _, err = _cli(["sweep", _config(tmp_path), "--vary", "beam.thickness=0.002",
                         "--out", tmp_path / "t.csv", "--scheduler", "not-an-address"],
                        capsys)
    assert code == 2 and "--scheduler" in err and err.count("\n") == 1


@pytest.mark.slow  # a cluster: `make test-slow`
def test_a_dask_cluster_without_workers_ends_the_sweep(tmp_path, capsys, monkeypatch):
    # (It waited forever.) A scheduler whose workers are all gone: one line, exit 2,
    # after the worker-less timeout (shortened here to 2 s).
    distributed = pytest.importorskip("distributed")
    from acld.study import engines as engines_module

    monkeypatch.setattr(engines_module, "WORKERLESS_TIMEOUT_S", 2.0)
    config = _config(tmp_path)
    with distributed.LocalCluster(n_workers=0, processes=False,
                                  dashboard_address=None) as cluster:
        start = time.perf_counter()
        code, _, err = _cli(["sweep", config, "--vary", "patches.0.start=0,0.05", "--out",
                             tmp_path / "t.csv", "--scheduler", cluster.scheduler_address],
                            capsys)
    assert code == 2 and err.count("\n") == 1 and "no Dask worker for 2 s" in err, err
    assert time.perf_counter() - start < 30
