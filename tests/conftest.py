"""Helpers shared by the test folders (pytest puts this folder on sys.path for them)."""

import contextlib
import os
import signal

import pytest

# A shell that starts pytest as a background job without job control (``pytest &`` in a
# script) makes it ignore SIGINT, and Python then keeps SIG_IGN instead of installing its
# KeyboardInterrupt handler: the tests of Ctrl-C handling would test nothing. They run as
# under a terminal whatever started them.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def ctrl_c_inside_the_model_build(monkeypatch):
    """TwinModel.from_scenario receives a Ctrl-C mid-build and swallows it, as a library's
    wrappers can (SWIG): a command must still stop once the build returns."""
    from twin.cosim import TwinModel

    real = TwinModel.from_scenario.__func__

    def build_with_a_ctrl_c(cls, *args, **kwargs):
        with contextlib.suppress(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(TwinModel, "from_scenario", classmethod(build_with_a_ctrl_c))
