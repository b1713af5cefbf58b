"""fork_map: the same list as a plain map, whatever the number of workers."""

from __future__ import annotations

import os

import pytest

from fxtquad._parallel import cores, fork_map


def test_results_keep_the_order_of_the_items_and_reach_on_result_in_order():
    offset = 7  # a closure: the workers are forked, not sent the function
    seen = []
    got = fork_map(lambda k: (k * k + offset, os.getpid()), range(40), workers=2, on_result=seen.append)
    assert [v for v, _ in got] == [k * k + offset for k in range(40)]
    assert seen == got
    assert os.getpid() not in {pid for _, pid in got}  # flown in the workers, not here


def test_one_worker_maps_here_and_a_worker_does_not_fork_again():
    assert {pid for pid in fork_map(lambda _: os.getpid(), range(5), workers=1)} == {os.getpid()}
    inner = fork_map(lambda _: fork_map(lambda k: (k, os.getpid()), range(3)), range(2), workers=2)
    for rows in inner:  # inside a worker the inner map runs serially, in that worker
        assert [k for k, _ in rows] == [0, 1, 2] and len({pid for _, pid in rows}) == 1
    assert cores() >= 1


def test_an_error_in_a_worker_reaches_the_caller():
    def fail(k):
        if k == 3:
            raise ValueError("item 3 is bad")
        return k

    with pytest.raises(ValueError, match="item 3 is bad"):
        fork_map(fail, range(6), workers=2)
    assert fork_map(lambda k: k, [], workers=2) == []


def test_a_worker_terminated_before_it_started_leaves_instead_of_waiting_forever():
    # A worker is forked inside deferred_interrupts (Ctrl-C and SIGTERM held back); a pool terminated before
    # a slow worker ran its initializer had its SIGTERM swallowed by the inherited handler, and the worker
    # then waited forever on the task queue's lock, and the pool's join with it (a hung test run).
    import signal

    from fxtquad import lifeline

    pid = os.fork()
    if pid == 0:  # the worker: its copy of the held signals says it was terminated while starting
        try:
            lifeline._CAUGHT.append(signal.SIGTERM)
            lifeline.child_init(os.getppid())
        finally:
            os._exit(0)  # reached only if child_init did not leave
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 128 + signal.SIGTERM


def test_a_block_that_held_a_signal_back_is_what_a_forked_worker_sees():
    import signal

    from fxtquad import lifeline

    lifeline._CAUGHT.append(signal.SIGINT)  # left by an earlier block
    before = signal.signal(signal.SIGTERM, signal.SIG_IGN)  # the SIGTERM the block re-raises at its end is ignored
    try:
        with lifeline.deferred_interrupts():
            assert lifeline._CAUGHT == []  # a fresh block starts empty
            signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)  # the handler in force holds SIGTERM back
            assert lifeline._CAUGHT == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, before)
        lifeline._CAUGHT.clear()
