"""What a command shows on the terminal and how it is stopped: its progress (``Progress``),
streams whose failing writes cannot stop it (``SafeStream``, ``one_line``), signals that unwind
it (``signals_raise``) and the figures' backend pinned for it (``matplotlib_agg``)."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO


class Progress:
    """Progress on ``stream`` (stderr): a tqdm bar when it is a terminal; otherwise (a log, CI) a
    line ``LABEL: 30% (3/10) 1.2 s`` each time another tenth of the work is done.

    ``bar(done, total)`` sets the progress to ``done`` of ``total`` (the callback every run takes)."""

    _open: weakref.WeakSet[Progress] = weakref.WeakSet()

    def __init__(self, label: str, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.label = label.strip()
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self._bar = None
        self._tenths = 0  # tenths of the work reported by lines
        self._t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if total <= 0:
            return
        if not self.terminal:
            self._line(min(done, total), total)
            return
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=self.label, file=self.stream, leave=True)
            Progress._open.add(self)
        if self._bar.total != total:
            self._bar.total = total
        self._bar.update(min(done, total) - self._bar.n)
        if done >= total:
            self.close()

    def _line(self, done: int, total: int) -> None:
        tenths = 10 * done // total
        if tenths <= self._tenths:
            return
        self._tenths = tenths
        wall = time.perf_counter() - self._t0
        try:
            print(
                f"{self.label}: {100 * done // total}% ({done}/{total}) {wall:.1f} s",
                file=self.stream,
                flush=True,
            )
        except (OSError, ValueError, AttributeError):  # a log that cannot be written stops no run
            pass

    def close(self) -> None:
        """End the bar's line (a message that follows starts on a line of its own)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            Progress._open.discard(self)

    @classmethod
    def close_all(cls) -> None:
        for bar in list(cls._open):
            bar.close()


class SafeStream:
    """A text stream whose failing writes (a closed pipe, a full disk) are dropped and remembered:
    printing can never abort a run whose results are still to be committed."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self.error: Exception | None = None

    def write(self, text: str) -> int:
        if self.error is None:
            try:
                return self._stream.write(text)
            except (OSError, ValueError) as err:  # ValueError: the stream was closed
                self.error = err
        return len(text)

    def flush(self) -> None:
        if self.error is None:
            try:
                self._stream.flush()
            except (OSError, ValueError) as err:
                self.error = err

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


def one_line(err: BaseException) -> str:
    """The exception and its notes (where the output folder stands) on one line."""
    if isinstance(err, OSError) and err.strerror:
        text = err.strerror + (f": {err.filename}" if err.filename else "")
    else:
        text = f"{type(err).__name__}: {err}"
    return "; ".join([text, *getattr(err, "__notes__", ())]).replace("\n", " ")


class Interrupted(BaseException):
    """SIGINT, SIGTERM or SIGHUP, raised in the main thread so the output folder is cleaned up."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def signals_raise() -> Iterator[None]:
    """While the command runs, SIGINT, SIGTERM and SIGHUP raise Interrupted (unless ignored)."""
    if threading.current_thread() is not threading.main_thread():  # only it may set handlers
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) not in (signal.SIG_IGN, None):
            previous[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def matplotlib_agg() -> Iterator[None]:
    """The figures draw on Agg canvases: pin matplotlib's backend to Agg for the command and its
    worker processes, so that whatever MPLBACKEND says (even no valid backend) cannot break it."""
    previous = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "agg"
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = previous
