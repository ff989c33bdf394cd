"""The tick thread's real-time policy (`wavego.executor.scheduling`) and its workers'."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from wavego.errors import ConfigError
from wavego.executor import scheduling
from wavego.executor.realtime import Worker
from wavego.executor.scheduling import normal_policy, realtime

linux = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"),
                           reason="no sched_setscheduler on this platform")


def _fifo_permitted() -> bool:
    if not hasattr(os, "sched_setscheduler"):
        return False
    with realtime(1) as grant:
        return grant.granted


@pytest.mark.parametrize("bad", [0, 100, -5, 1.5, "50", True])
def test_priority_outside_fifo_range_is_a_config_error(bad: object) -> None:
    with pytest.raises(ConfigError, match="rt_priority"), realtime(bad):  # type: ignore[arg-type]
        pass


def test_not_requested_changes_nothing() -> None:
    before = os.sched_getscheduler(0) if hasattr(os, "sched_getscheduler") else None
    with realtime(None) as grant:
        assert not grant.granted and grant.requested is None
        if before is not None:
            assert os.sched_getscheduler(0) == before


@linux
def test_refusal_is_reported_and_the_block_still_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*_: object) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(scheduling.os, "sched_setscheduler", refuse)
    ran = False
    with realtime(50) as grant:
        ran = True
    assert ran and grant.requested == 50 and not grant.granted
    assert "not permitted" in grant.reason


@linux
def test_fifo_inside_the_block_and_the_old_policy_after() -> None:
    if not _fifo_permitted():
        pytest.skip("SCHED_FIFO not permitted here (no CAP_SYS_NICE / RLIMIT_RTPRIO)")
    before = os.sched_getscheduler(0)
    with realtime(50) as grant:
        assert grant.granted
        assert os.sched_getscheduler(0) == os.SCHED_FIFO
        assert os.sched_getparam(0).sched_priority == 50
    assert os.sched_getscheduler(0) == before


@linux
def test_workers_started_by_a_realtime_thread_run_under_the_normal_policy() -> None:
    if not _fifo_permitted():
        pytest.skip("SCHED_FIFO not permitted here (no CAP_SYS_NICE / RLIMIT_RTPRIO)")
    seen: dict[str, int] = {}
    with realtime(50):
        plain = threading.Thread(target=lambda: seen.update(plain=os.sched_getscheduler(0)))
        plain.start()
        plain.join()
        worker = Worker("test-sched")
        try:
            seen["worker"] = int(worker.submit(lambda _: os.sched_getscheduler(0),  # type: ignore[arg-type,return-value]
                                               None).result(timeout=5))
        finally:
            worker.close()
    assert seen["plain"] == os.SCHED_FIFO  # what normal_policy is there for: inheritance
    assert seen["worker"] == os.SCHED_OTHER


@linux
def test_normal_policy_leaves_a_normal_thread_alone() -> None:
    before = os.sched_getscheduler(0)
    normal_policy()
    assert os.sched_getscheduler(0) == before


def test_deploy_refuses_a_bad_priority_before_it_waits_for_a_robot(tmp_path: Path) -> None:
    from wavego.assembly import RunConfig
    from wavego.deploy.run import deploy_episode
    from wavego.sim.episodes import make_suite

    with pytest.raises(ConfigError, match="rt_priority"):
        deploy_episode(make_suite("id", 1, 0)[0], RunConfig(), "ros2", tmp_path / "d",
                       rt_priority=0)
    assert not (tmp_path / "d").exists()
