"""SIGTERM and Ctrl-C as exceptions (lpvkit.termination): raised at once, or held until the next held call begins.

The signal is sent by the process to itself (`os.kill`), so it lands at a known point: Python runs the
handler right after the call that sent it. The same property on MLflow's real SQLite store (a SIGTERM
inside a write never leaves this process holding the database lock) is in tests/test_tracking_retry.py.
"""

from __future__ import annotations

import os
import signal

import pytest

from lpvkit.termination import Terminated, terminate_as_exit, termination_held


def sigterm() -> None:
    """Send SIGTERM to this process; its handler runs before this returns."""
    os.kill(os.getpid(), signal.SIGTERM)


def ctrl_c() -> None:
    """Send SIGINT to this process, as a Ctrl-C on its terminal does."""
    os.kill(os.getpid(), signal.SIGINT)


def test_outside_a_held_call_the_signal_raises_at_once():
    done = []
    with pytest.raises(Terminated) as raised, terminate_as_exit() as received:
        sigterm()
        done.append("after")
    assert raised.value.code == 128 + signal.SIGTERM and received == [signal.SIGTERM] and done == []


def test_a_held_call_runs_whole_and_the_next_one_raises_before_its_work():
    done = []
    with pytest.raises(Terminated), terminate_as_exit() as received:
        with termination_held():
            sigterm()
            done.append("first, to its end")
        done.append("between calls")
        with termination_held():
            done.append("second")  # never runs
    assert done == ["first, to its end", "between calls"] and received == [signal.SIGTERM]


def test_a_nested_held_call_does_not_raise_inside_the_outer_one():
    done = []
    with pytest.raises(Terminated), terminate_as_exit():
        with termination_held():
            sigterm()
            with termination_held():
                done.append("inner")
            done.append("outer, to its end")
        with termination_held():
            done.append("next")  # never runs
    assert done == ["inner", "outer, to its end"]


def test_only_the_first_signal_raises_so_cleanup_runs_whole():
    cleaned = []
    with pytest.raises(Terminated), terminate_as_exit() as received:
        try:
            with termination_held():
                sigterm()
            with termination_held():
                pass  # raises the held signal
        finally:
            with termination_held():
                sigterm()  # a second SIGTERM (Snakemake sends it again): recorded, not raised
                cleaned.append("marked FAILED")
            with termination_held():
                cleaned.append("deleted")
    assert cleaned == ["marked FAILED", "deleted"] and received == [signal.SIGTERM, signal.SIGTERM]


def test_a_signal_held_but_never_raised_stays_in_the_list_and_is_forgotten_after_the_block():
    with terminate_as_exit() as received, termination_held():
        sigterm()
    assert received == [signal.SIGTERM]
    with terminate_as_exit() as received, termination_held():  # a new block: the old signal is not raised here
        pass
    assert received == []


def test_a_ctrl_c_is_a_keyboard_interrupt_held_like_a_sigterm(python_sigint):
    done = []
    with pytest.raises(KeyboardInterrupt), terminate_as_exit() as received:
        with termination_held():
            ctrl_c()
            done.append("held call, to its end")
        with termination_held():
            done.append("next")  # never runs
    assert done == ["held call, to its end"] and received == []
    with pytest.raises(KeyboardInterrupt), terminate_as_exit():
        ctrl_c()  # outside a held call: at once, as Python's own handler
        done.append("never")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


def test_an_ignored_ctrl_c_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with terminate_as_exit(), termination_held():
            ctrl_c()
        with terminate_as_exit():
            ctrl_c()
    finally:
        signal.signal(signal.SIGINT, previous)


def test_held_calls_outside_terminate_as_exit_change_nothing():
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: None)
    try:
        with termination_held():
            sigterm()  # the handler in place (a no-op here) runs as usual
        with termination_held():
            pass
    finally:
        signal.signal(signal.SIGTERM, previous)
