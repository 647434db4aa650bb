"""Threads: the thread budget, the single-threaded BLAS, and a field whose values do not
depend on how many threads evaluate it (core/threads.py)."""
from __future__ import annotations

import sys
import threading

import numpy as np
import pytest
from threadpoolctl import threadpool_info

import core.field.descriptor as descriptor
from core.field.descriptor import DescriptorField, load_field
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene
from core.threads import SINGLE_THREADED_BLAS, THREAD_VARIABLES, SingleThreadedBlas, available_cores, thread_budget


def _blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


@pytest.fixture
def no_thread_variables(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_the_budget_is_the_cores_unless_a_thread_variable_says_fewer(no_thread_variables):
    assert thread_budget() == available_cores()
    no_thread_variables.setenv("OMP_NUM_THREADS", "1")
    assert thread_budget() == 1
    no_thread_variables.setenv("OMP_NUM_THREADS", "64")
    assert thread_budget() == available_cores()                 # never more than the cores
    for junk in ("", "0", "-3", "two"):
        no_thread_variables.setenv("OMP_NUM_THREADS", junk)
        assert thread_budget() == available_cores(), junk


def test_single_threaded_blas_inside_restored_outside_and_shared_by_threads():
    if max(_blas_threads()) == 1:
        pytest.skip("the BLAS already runs one thread")
    before = _blas_threads()
    guard = SingleThreadedBlas()
    assert guard.active
    inside, release = threading.Event(), threading.Event()

    def other():
        with guard:
            inside.set()
            release.wait(10)

    worker = threading.Thread(target=other)
    with guard:
        assert set(_blas_threads()) == {1}
        worker.start()
        inside.wait(10)
    assert set(_blas_threads()) == {1}              # the other thread is still inside
    release.set()
    worker.join()
    assert _blas_threads() == before


def test_without_threadpoolctl_the_guard_changes_nothing_and_the_field_runs_one_bucket_at_a_time(monkeypatch):
    monkeypatch.setitem(sys.modules, "threadpoolctl", None)     # import fails
    guard = SingleThreadedBlas()
    before = _blas_threads()
    with guard:
        assert _blas_threads() == before
    assert not guard.active
    monkeypatch.setattr(descriptor, "SINGLE_THREADED_BLAS", guard)
    field = DescriptorField(load_field(load_preset("trained").field_path), threads=2)
    assert field.workers == 1


def test_the_field_takes_the_budget_up_to_its_bucket_thread_cap(monkeypatch):
    field = DescriptorField(load_field(load_preset("trained").field_path))
    monkeypatch.setattr(descriptor, "thread_budget", lambda: 1)
    assert field.workers == 1
    monkeypatch.setattr(descriptor, "thread_budget", lambda: 64)
    assert field.workers == descriptor.BUCKET_THREADS
    assert DescriptorField(field.weights, threads=6).workers == 6          # asked for: given


def test_a_blas_threadpoolctl_cannot_set_leaves_the_guard_inactive(monkeypatch):
    import threadpoolctl

    class NoBlas(threadpoolctl.ThreadpoolController):
        def info(self):
            return [lib for lib in super().info() if lib["user_api"] != "blas"]

    monkeypatch.setattr(threadpoolctl, "ThreadpoolController", NoBlas)
    guard = SingleThreadedBlas()
    assert not guard.active
    with guard:
        pass


def test_the_field_gives_the_same_values_on_any_number_of_threads_and_leaves_the_blas_alone(pair):
    kp, _ = build_keypoint_scene(pair[1])
    q = np.concatenate([kp.points, kp.points[::3] + 0.05])
    weights = load_field(load_preset("trained").field_path)
    before = _blas_threads()
    one = DescriptorField(weights, threads=1, bucket_tokens=256).describe(kp, q)
    two = DescriptorField(weights, threads=2, bucket_tokens=256).describe(kp, q)
    assert SINGLE_THREADED_BLAS.active and DescriptorField(weights, threads=2).workers == 2
    np.testing.assert_array_equal(one, two)
    assert _blas_threads() == before


def test_the_responsiveness_benchmark_times_the_field_and_the_waiting_thread(pair):
    from core.bench.responsiveness import measure

    kp, _ = build_keypoint_scene(pair[1])
    field = DescriptorField(load_field(load_preset("trained").field_path), threads=2)
    run = measure(field, kp, np.concatenate([kp.points] * 3), rounds=2)
    assert run["seconds"] > 0
    assert 0 <= run["wait_ms_p50"] <= run["wait_ms_p99"] <= run["wait_ms_max"]
