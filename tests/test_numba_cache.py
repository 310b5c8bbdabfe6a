"""The test suite's guard on numba's cache saves (tests/conftest.py): two pytest-xdist
workers share the cache, and numba's index read-modify-write is not atomic across processes."""

from __future__ import annotations

import fcntl
import os
import threading

from numba.core.caching import IndexDataCacheFile


def test_cache_saves_wait_for_the_lock_and_keep_both_signatures(tmp_path) -> None:
    cache = IndexDataCacheFile(str(tmp_path), "kernel-1", source_stamp=(0.0, 0))
    lock_path = os.path.join(str(tmp_path), "numba-cache-save.lock")
    saved = threading.Event()
    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process's save in progress
        worker = threading.Thread(target=lambda: (cache.save("float64", b"B"), saved.set()))
        worker.start()
        assert not saved.wait(0.3), "a save ran while another process held the lock"
        # What the other process saves under the lock: a new signature of the same kernel.
        cache._save_index({"float32": cache._data_name(1)})
        cache._save_data(cache._data_name(1), b"A")
        fcntl.flock(lock, fcntl.LOCK_UN)
    worker.join(10)
    assert saved.is_set()
    # The waiting save read the index after the other one: a fresh data file, both kept.
    assert cache.load("float32") == b"A"
    assert cache.load("float64") == b"B"
