"""Ctrl-C while CasADi builds a model: held until the build is done, then raised; Ctrl-C
and SIGTERM held while a sweep case's log and row are handed over; Ctrl-C ignored while a
log is closed.

A KeyboardInterrupt raised while CasADi's SWIG wrappers run can be swallowed by them (the
second CLI audit saw 2 of 14 timed Ctrl-C during ``twin run``'s model build lost: the run then
completed and replaced the user's log). Around a build the SIGINT handler only records the
signal, and the interrupt is raised once the build has returned, where nothing can eat it.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def held_while_building() -> Iterator[None]:
    """Hold SIGINT inside the block; raise KeyboardInterrupt after it if one came.

    Only in the main thread (signal handlers cannot be set elsewhere: a Dask worker thread
    runs the block unchanged). An exception from the block itself goes first."""
    with _held((signal.SIGINT,)):
        yield


@contextmanager
def held_until_done() -> Iterator[None]:
    """Hold SIGINT, and SIGTERM where a Python handler takes it (the commands turn it into
    KeyboardInterrupt), inside the block; one that came is raised after it (main thread
    only, as above). For steps that must end together: a sweep case's log put in place and
    its row handed over, so that a stop cannot leave one without the other."""
    with _held(tuple(sig for sig in (signal.SIGINT, signal.SIGTERM)
                     if callable(signal.getsignal(sig)))):
        yield


@contextmanager
def _held(signals: tuple[int, ...]) -> Iterator[None]:
    """Record ``signals`` inside the block instead of acting on them; KeyboardInterrupt
    after it if one came (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum))
                for sig in signals}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if caught:
        raise KeyboardInterrupt


@contextmanager
def ignored_while_closing() -> Iterator[None]:
    """Ignore SIGINT inside the block: a second Ctrl-C while a log is closed and renamed
    would leave it without its summary and footer (main thread only, as above)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
