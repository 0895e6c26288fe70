"""Progress bars for the command line's long work: one small adapter over ``rich``.

The numerical modules report progress through plain callbacks and know nothing of a terminal:
the placement search calls ``progress(label, done, total)`` for each group (exhaustive chunks,
Dask chunks, the sets branch and bound has settled — pruned plus scored — of all sets), and
``note(text)`` when the object has one (the estimate of a long exhaustive run).  :class:`Progress`
is that callable.  It draws one ``rich`` bar per label (description, bar, percentage, done/total,
rate, elapsed time and time remaining) on stderr, and keeps each finished bar, as the hand-written
line before it did.

Silence.  The bar is drawn only when stdout and stderr are both terminals, and not with
``--quiet``: a captured or redirected run (tests, ``--json > file``, a pipe) gets no bar and no
control characters, and stdout — the summary lines, the one JSON object — is the same with and
without the bar, byte for byte.  Notes are lines for the user, not progress: they go to stderr
always (also quiet, also redirected).

``rich`` is imported only when a bar is drawn (the command line's start-up imports typer only).
A Ctrl-C inside the bar's ``with`` block stops the display (the refresh thread is joined, the
cursor restored) and the KeyboardInterrupt goes on to the command line, which exits with 130.
"""

from __future__ import annotations

import sys
from typing import TextIO

REFRESH_PER_SECOND = 5       # redraws a second: enough to see a rate, cheap beside the work
SPEED_WINDOW = 10.0          # seconds over which rich estimates the rate and the time remaining


def _terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):     # a closed or replaced stream
        return False


class Progress:
    """``progress(label, done, total)`` for long work: a ``rich`` bar per label, or nothing.

    Parameters
    ----------
    quiet : bool
        No bar (notes are still written).
    console : rich.console.Console, optional
        Draw on this console and ignore whether stdout is a terminal (tests pass
        ``Console(force_terminal=True, file=io.StringIO())``).  Default: a console on stderr,
        used only when stdout and stderr are terminals.
    unit : str
        What ``done`` and ``total`` count (``"sets"``; ``"steps"`` for a time integration).
    transient : bool
        Remove the bars when the display stops (a loop over a command's cases: the terminal is left
        as it was); by default they stay (the search's groups).

    Use it as a context manager (``with Progress(quiet) as bar: run_search(..., progress=bar)``):
    leaving the block, also by an exception, stops the display.
    """

    def __init__(self, quiet: bool = False, console=None, unit: str = "sets", transient: bool = False):
        self.unit, self.transient = unit, transient
        self._console = console
        self.enabled = not quiet and (console is not None or (_terminal(sys.stdout) and _terminal(sys.stderr)))
        self._bars = None            # rich.progress.Progress, made at the first report
        self._tasks: dict[str, int] = {}

    # -- the callbacks --------------------------------------------------------------------
    def __call__(self, label: str, done: int, total: int) -> None:
        """``done`` of ``total`` units of the work ``label``; a new label starts a new bar below, and the
        previous one stays as it was last reported (a branch and bound stopped at its time limit shows
        the share it settled, not 100 %)."""
        if not self.enabled:
            return
        bars = self._start()
        task = self._tasks.get(label)
        if task is None:
            task = self._tasks[label] = bars.add_task(label, total=max(int(total), 0), detail="")
        bars.update(task, completed=min(int(done), int(total)), total=max(int(total), 0))

    def detail(self, label: str, text: str) -> None:
        """A short text after ``label``'s bar (branch and bound: nodes, best value, gap)."""
        if self.enabled and label in self._tasks:
            self._bars.update(self._tasks[label], detail=text)

    def note(self, text: str) -> None:
        """A line for the user (the estimate of a long run): above the bars, or on stderr."""
        if self._bars is not None:
            self._bars.console.print(text, markup=False, highlight=False, soft_wrap=True)
        elif self._console is not None:
            self._console.print(text, markup=False, highlight=False, soft_wrap=True)
        else:
            sys.stderr.write(text + "\n")
            sys.stderr.flush()

    def task(self, label: str):
        """``(done, total) -> None`` for one piece of work (a callback without a label)."""
        return lambda done, total: self(label, done, total)

    # -- the display ----------------------------------------------------------------------
    def _start(self):
        if self._bars is None:
            self._bars = _rich_progress(self._console, self.unit, self.transient)
            self._bars.start()
        return self._bars

    def close(self) -> None:
        """Stop the display (the bars stay on the terminal)."""
        if self._bars is not None:
            self._bars.stop()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _stderr_console():
    """The console of the command line's bars: stderr."""
    from rich.console import Console

    return Console(stderr=True)


def _rich_progress(console, unit: str, transient: bool = False):
    """A rich Progress with the columns of :class:`Progress` (rich imported here, not at start-up)."""
    from rich.progress import (BarColumn, ProgressColumn, TaskProgressColumn, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)
    from rich.progress import Progress as Bars
    from rich.text import Text

    class CountColumn(ProgressColumn):
        """'303,031/303,031 sets'."""

        def render(self, task) -> Text:
            return Text(f"{int(task.completed):,}/{int(task.total or 0):,} {unit}")

    class RateColumn(ProgressColumn):
        """'1.2 M sets/s' from rich's windowed speed estimate; blank until there is one."""

        def render(self, task) -> Text:
            speed = task.finished_speed or task.speed
            if not speed:
                return Text("")
            for scale, prefix in ((1e9, "G "), (1e6, "M "), (1e3, "k ")):
                if speed >= scale:
                    return Text(f"{speed / scale:.1f} {prefix}{unit}/s")
            return Text(f"{speed:.3g} {unit}/s")

    console = console if console is not None else _stderr_console()
    return Bars(
        TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(), CountColumn(), RateColumn(), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
        TextColumn("{task.fields[detail]}"),
        console=console, refresh_per_second=REFRESH_PER_SECOND, speed_estimate_period=SPEED_WINDOW,
        redirect_stdout=False, redirect_stderr=False, transient=transient)


def each(items, label: str, unit: str, quiet: bool = False):
    """The items of ``items``, one at a time, under a transient bar ``label`` counting ``unit``
    (the command line's loops over cases and figures)."""
    items = list(items)
    with Progress(quiet, unit=unit, transient=True) as bar:
        for k, item in enumerate(items):
            bar(label, k, len(items))
            yield item
        bar(label, len(items), len(items))
