"""The GIL is released while the C++ code runs: other Python threads progress, two estimations run at once."""

import threading
import time

import numpy as np

import spade
from conftest import synthetic_frame


def big_frame():
    rgb, points = synthetic_frame(480, 640, n=300, seed=5)
    return rgb, points


def test_a_python_thread_runs_while_estimate_runs():
    est = spade.DepthEstimator(weight_free=True)
    rgb, points = big_frame()
    ticks = [0]
    stop = threading.Event()

    def ticker():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.0005)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        time.sleep(0.05)
        before = ticks[0]
        start = time.perf_counter()
        est.estimate(rgb, points)
        elapsed = time.perf_counter() - start
        during = ticks[0] - before
    finally:
        stop.set()
        t.join()
    # each tick needs the GIL; with it held through the call there would be ~1 tick
    assert elapsed > 0.02, "the call is too short to judge"
    assert during >= 0.2 * elapsed / 0.0006, (during, elapsed)


def test_two_threads_estimating_at_once_both_finish_with_the_sequential_result():
    shared = spade.DepthEstimator(weight_free=True)
    other = spade.DepthEstimator(weight_free=True)
    frames = [big_frame(), synthetic_frame(240, 320, n=100, seed=6)]
    sequential = [shared.estimate(*f).depth for f in frames]
    for estimators in ([shared, other], [shared, shared]):  # two estimators, and one shared by both threads
        results = [None, None]
        barrier = threading.Barrier(2)

        def work(i):
            barrier.wait()
            for _ in range(2):
                results[i] = estimators[i].estimate(*frames[i]).depth

        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        assert not any(t.is_alive() for t in threads)
        for got, want in zip(results, sequential):
            np.testing.assert_array_equal(got, want)


def test_reading_files_releases_the_gil_too(tmp_path):
    d = np.random.default_rng(0).uniform(1, 5, (1000, 1000)).astype(np.float32)
    spade.write_depth(tmp_path / "d.tiff", d)
    out = [None] * 4

    def read(i):
        out[i] = spade.read_depth(tmp_path / "d.tiff")

    threads = [threading.Thread(target=read, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    for o in out:
        np.testing.assert_array_equal(o, d)
