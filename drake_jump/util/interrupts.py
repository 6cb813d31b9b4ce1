"""Ctrl-C (SIGINT) and SIGTERM for the command line: the first one stops the work, and
the best result so far is written while any further ones wait.

:func:`install` (the first thing ``drake-jump`` does, before its heavy imports) makes
both signals raise KeyboardInterrupt in the main thread, as Ctrl-C does by default, so
that SIGTERM, what ``timeout`` and batch schedulers send, ends a run the way Ctrl-C
does: the best result so far written. Only the first signal raises: the ones after it
are recorded and otherwise ignored, so that a second Ctrl-C (a key pressed twice)
cannot cut short the writing of the result the first one asked for. SIGQUIT (Ctrl-\\)
and SIGKILL still end the process at once.

The exit status of an interrupted command is 128 + the number of the first signal:
130 after SIGINT, 143 after SIGTERM (:func:`exit_status`).

This module imports nothing but the standard library, so that it can run before
anything else.
"""

from __future__ import annotations

import signal

TYPE_CHECKING = False  # typing itself is 10-15 ms of a start
if TYPE_CHECKING:
    from collections.abc import Callable
    from types import FrameType

HANDLED: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop a command with its best result."""
EXIT_INTERRUPTED = 128 + signal.SIGINT
"""Exit status after Ctrl-C (and after a KeyboardInterrupt with no signal)."""

_received: list[int] = []
"""The signals received since :func:`install`, in order."""
_quiet = [False]
"""True after :func:`finish`: the command is done, a signal changes nothing."""


def _handler(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    if len(_received) == 1 and not _quiet[0]:
        raise KeyboardInterrupt
    # a later signal waits: the first one's result is being written


def install() -> Callable[[], None]:
    """Handle SIGINT and SIGTERM as this module says (from the main thread; elsewhere
    nothing changes); a function that puts the previous handlers back."""
    previous = {}
    try:
        for s in HANDLED:
            previous[s] = signal.signal(s, _handler)
    except ValueError:  # not the main thread: Python's handling stays
        for s, handler in previous.items():
            signal.signal(s, handler)
        return lambda: None
    _received.clear()
    _quiet[0] = False

    def restore() -> None:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)

    return restore


def finish() -> None:
    """The command is done and its status decided: from now on both signals are ignored,
    also while the interpreter exits (Python puts back the default handlers of the
    signals it handles as it exits, and a late Ctrl-C would then kill the process with
    SIGINT instead of the status)."""
    _quiet[0] = True
    try:
        for s in HANDLED:
            signal.signal(s, signal.SIG_IGN)
    except ValueError:  # not the main thread
        pass


def received() -> int | None:
    """The first signal received since :func:`install`, or None."""
    return _received[0] if _received else None


def exit_status() -> int:
    """128 + the first signal received (130 when there was none: a KeyboardInterrupt
    raised otherwise)."""
    first = received()
    return EXIT_INTERRUPTED if first is None else 128 + int(first)
