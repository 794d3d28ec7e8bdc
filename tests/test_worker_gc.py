"""The campaign pool's workers freeze their heap after their first task of each kind
(fbwhq.report.campaign._settle_heap, WORKER_GC_FREEZE; issue 16, session 9): only in a worker, once per
task function, after a collection (nothing that is garbage then is kept), and not at all when switched off.
The report's bytes with frozen workers equal those drawn in one process: tests/test_report_parallel.py."""

import gc

from fbwhq.executors import process_pool
from fbwhq.report import campaign


def _freeze_count():
    return gc.get_freeze_count()


def _make_cycle_garbage():
    a = []
    a.append(a)          # a cycle, garbage once this returns
    return None


def _task_counts(switch):
    campaign.WORKER_GC_FREEZE = switch
    out = []
    for fn in (_freeze_count, _freeze_count, _make_cycle_garbage, _freeze_count):
        res = campaign._timed(fn)[0]
        out.append((fn.__name__, res, gc.get_freeze_count(), len(campaign._FROZEN_AFTER)))
    return out


def test_settle_heap_does_nothing_in_the_callers_process():
    before = gc.get_freeze_count()
    campaign._settle_heap(_freeze_count)
    assert gc.get_freeze_count() == before
    assert _freeze_count not in campaign._FROZEN_AFTER


def test_a_worker_freezes_once_per_task_function_after_its_first_task():
    with process_pool(1) as ex:
        rows = ex.submit(_task_counts, True).result()
    (n1, r1, f1, k1), (n2, r2, f2, k2), (n3, _, f3, k3), (n4, r4, f4, k4) = rows
    assert r1 == 0 and f1 > 0 and k1 == 1            # nothing frozen while the first task ran; frozen after it
    assert r2 == f1 and f2 == f1 and k2 == 1         # the second task of the same function: no new freeze
    assert f3 >= f2 and k3 == 2                      # a new function: frozen again after its first task
    assert r4 == f3 and f4 == f3 and k4 == 2


def test_a_worker_with_the_switch_off_freezes_nothing():
    with process_pool(1) as ex:
        rows = ex.submit(_task_counts, False).result()
    assert all(f == 0 and k == 0 for _n, _r, f, k in rows)
