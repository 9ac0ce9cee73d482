"""Ctrl-C during a model build is held, then raised (twin.commands.interrupts)."""

import os
import signal
import threading

import pytest

from twin.commands.interrupts import held_while_building


def test_a_ctrl_c_inside_is_raised_after_the_block():
    done = []
    with pytest.raises(KeyboardInterrupt), held_while_building():
        os.kill(os.getpid(), signal.SIGINT)  # what a user's Ctrl-C sends
        done.append("the build went on")
    assert done == ["the build went on"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_no_ctrl_c_no_interrupt_and_the_blocks_own_error_goes_first():
    with held_while_building():
        pass
    with pytest.raises(ValueError), held_while_building():
        os.kill(os.getpid(), signal.SIGINT)
        raise ValueError("a bad file")


def test_outside_the_main_thread_the_block_runs_unchanged():
    seen = []

    def work():
        with held_while_building():
            seen.append(threading.current_thread().name)

    t = threading.Thread(target=work, name="worker")
    t.start()
    t.join()
    assert seen == ["worker"]


def test_held_until_done_holds_sigterm_too_where_python_handles_it():
    from twin.commands.interrupts import held_until_done

    def raise_interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        done = []
        with pytest.raises(KeyboardInterrupt), held_until_done():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGINT)
            done.append("both steps ended together")
        assert done == ["both steps ended together"]
        assert signal.getsignal(signal.SIGTERM) is raise_interrupt
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)
