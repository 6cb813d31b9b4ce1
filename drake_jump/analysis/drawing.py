"""Drawing a folder's figures on two processes: which to draw where, and the fork.

A :class:`Drawing` is one figure (or animation) of a folder: its files, its cost in CPU
seconds (:data:`DRAWING_COST`) and what draws and writes it. :func:`drawn` shares a
list of them between this process and a forked one (:func:`forked`) so that both have
about as much to do, the rest of the folder (tables, pages) being written here
meanwhile; where a process cannot be forked (:func:`can_fork`), all are drawn here.
Drawings only write files, so the folder is the same whichever process drew what.
"""

from __future__ import annotations

import gc
import multiprocessing
import sys
import threading
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Drawing:
    """A figure (or an animation) of a folder: its files, its cost, and what draws and
    writes them."""

    files: list[str]
    """Their names in the folder."""
    cost: float
    """CPU seconds of drawing and writing them (a relative measure: :data:`DRAWING_COST`)."""
    draw: Callable[[], Any]


DRAWING_COST: dict[str, float] = {
    "stick": 0.5,
    "muscles": 1.15,
    "time_series": 0.9,
    "work": 0.3,
    "energy": 0.35,
    "animation": 1.05,
}
"""CPU seconds of making and writing a report's figures (PNG and SVG) and its animation,
3 conditions: how :func:`drawn` shares them between two processes."""
REST_COST = 0.35
"""The same for the rest of a report (its replays, tables and pages)."""


def can_fork() -> bool:
    """Whether a process may be forked here: a platform with ``fork`` and no other thread
    (one holding a lock at the fork would leave it locked in the child)."""
    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def draw_all(drawings: Sequence[Drawing]) -> None:
    for drawing in drawings:
        with collector_paused():
            drawing.draw()


@contextmanager
def collector_paused():
    """Python's cyclic garbage collector paused (if it runs) in the body.

    A figure is some hundred thousand linked matplotlib objects, made and drawn at once:
    the collections their allocation triggers walk all the objects of the process (a
    study's: some 200 000) again and again, about a tenth of a report's drawing time. Paused
    while one figure is made and written, the figure's garbage is collected by the next
    collection after it, in one pass."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _child_runs(work: Callable[[], Any]) -> None:
    try:
        work()
    except BaseException:  # noqa: BLE001 - the parent runs it again and reports the error
        sys.exit(1)


@contextmanager
def forked(work: Callable[[], Any], enabled: bool = True):
    """Run ``work`` (which only writes files) in a forked process while the body of the
    ``with`` runs here, when ``enabled`` and this process may fork (:func:`can_fork`);
    else here, before the body. Leaves only when ``work`` is done; ``work`` is run again
    here if the forked process failed (so that its error is raised here)."""
    if not enabled or not can_fork():
        work()
        yield
        return
    sys.stdout.flush()  # the child must not write out a copy of what is buffered here
    sys.stderr.flush()
    child = multiprocessing.get_context("fork").Process(
        target=_child_runs, args=(work,), daemon=True
    )
    child.start()
    try:
        yield
        child.join()
    finally:
        if child.is_alive():
            child.terminate()
            child.join()
    if child.exitcode != 0:
        work()


@contextmanager
def drawn(drawings: Sequence[Drawing], workers: int, rest_cost: float = REST_COST):
    """Draw ``drawings``: with ``workers`` >= 2, those of about half the cost in a forked
    process (:func:`forked`) while the rest are drawn here and the body of the ``with``
    runs (its cost ``rest_cost``, CPU seconds), else all here first. Leaves only when
    all are written."""
    if workers < 2 or len(drawings) < 2 or not can_fork():
        draw_all(drawings)
        yield
        return
    # the costliest first, each to the process with less to do (the body's work here)
    here, there, load = [], [], [rest_cost, 0.0]
    for drawing in sorted(drawings, key=lambda d: -d.cost):
        side = 0 if load[0] <= load[1] else 1
        (here, there)[side].append(drawing)
        load[side] += drawing.cost
    with forked(lambda: draw_all(there)):
        draw_all(here)
        yield


__all__ = [
    "DRAWING_COST",
    "REST_COST",
    "Drawing",
    "can_fork",
    "collector_paused",
    "draw_all",
    "drawn",
    "forked",
]
