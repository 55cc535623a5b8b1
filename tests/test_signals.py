"""glider_ros.signals: SIGINT and SIGTERM as an interrupt for the command lines (ROS-free)."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from glider_ros.signals import (SignalInterrupt, exit_status, signal_number,
                                signals_as_interrupt)


@pytest.fixture
def guarded():
    """SIGINT and SIGTERM end the test with an error, never the session, were the helper
    not to handle them; the test session's handlers come back afterwards."""
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def escaped(signum, _frame):
        raise AssertionError(f'{signal.Signals(signum).name} reached the handler before')
    for s in previous:
        signal.signal(s, escaped)
    yield escaped
    for s, handler in previous.items():
        signal.signal(s, handler)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_the_first_signal_is_raised_and_the_cleanup_is_not_cut_short(guarded, sig):
    """The first signal raises SignalInterrupt (a KeyboardInterrupt: what ``except
    KeyboardInterrupt`` cleanups already catch) with its number; a second one during the
    cleanup is ignored (repair's removal of its partial output, real_flight's stop of its
    nodes: a second Ctrl-C raised in the middle of it); the handlers before come back."""
    cleaned = []
    with pytest.raises(SignalInterrupt) as caught:
        with signals_as_interrupt():
            try:
                os.kill(os.getpid(), sig)
                pytest.fail('the signal was not raised')
            finally:
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGTERM)
                cleaned.append(True)
    assert cleaned == [True]
    assert isinstance(caught.value, KeyboardInterrupt)
    assert caught.value.signum == sig and caught.value.name == signal.Signals(sig).name
    assert signal_number(caught.value) == sig and exit_status(caught.value) == 128 + sig
    assert signal.getsignal(signal.SIGINT) is guarded
    assert signal.getsignal(signal.SIGTERM) is guarded


def test_a_plain_keyboard_interrupt_is_sigint():
    """Python's own Ctrl-C (no signum): SIGINT, exit status 130."""
    assert signal_number(KeyboardInterrupt()) == signal.SIGINT
    assert exit_status(KeyboardInterrupt()) == 130


def test_only_the_signals_given_are_taken(guarded):
    """``signals=(SIGTERM,)`` leaves SIGINT to the handler before."""
    with signals_as_interrupt((signal.SIGTERM,)):
        assert signal.getsignal(signal.SIGINT) is guarded
        with pytest.raises(SignalInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            pytest.fail('the signal was not raised')


def test_an_ignored_sigint_stays_ignored():
    """A job a non-interactive shell starts in the background has SIGINT ignored (POSIX);
    the block leaves it so, as Python does, and still raises SIGTERM. In a child, whose
    SIGINT is ignored before Python starts."""
    script = textwrap.dedent('''
        import os, signal, sys
        from glider_ros.signals import SignalInterrupt, signals_as_interrupt
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        try:
            with signals_as_interrupt():
                assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
                os.kill(os.getpid(), signal.SIGINT)
                print('SIGINT ignored')
                os.kill(os.getpid(), signal.SIGTERM)
                print('SIGTERM not raised')
        except SignalInterrupt as exc:
            print('raised', exc.name)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    ''')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ['SIGINT ignored', 'raised SIGTERM']
