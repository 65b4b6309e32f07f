"""What every report-writing command line shares: ``--out`` and ``--overwrite``, checked first.

A report (``results/*.md``) is never replaced unless ``--overwrite`` is given, and its folder is
checked before any work (``wpmpc_gym.files.check_new_file``); a refusal is one line, exit 2.
"""

from __future__ import annotations

import argparse
import functools
import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, NoReturn

from wpmpc_gym.files import FileFormatError, check_new_file


def add_report_arguments(ap: argparse.ArgumentParser, default: str | None,
                         help_out: str = "the Markdown report") -> None:
    """``--out`` (default ``default``) and ``--overwrite``."""
    ap.add_argument("--out", default=default, help=help_out)
    ap.add_argument("--overwrite", action="store_true", help="replace the report if it exists")


def parse_report_args(ap: argparse.ArgumentParser, argv: list[str] | None,
                      default_out: Callable[[argparse.Namespace], str] | None = None
                      ) -> argparse.Namespace:
    """Parse ``argv``; fill ``args.out`` from ``default_out(args)`` when it depends on other
    options; refuse an existing report without ``--overwrite`` (``ap.error``)."""
    args = ap.parse_args(argv)
    if args.out is None and default_out is not None:
        args.out = default_out(args)
    try:
        check_new_file(args.out, args.overwrite)
    except FileFormatError as exc:
        ap.error(str(exc))
    return args


#: Exit status of a command stopped by Ctrl-C: 128 + SIGINT, the shell's convention.
INTERRUPTED = 130


def interruptible(name: str) -> Callable[[Callable[..., int]], Callable[..., int]]:
    """A command's ``main`` that answers Ctrl-C with one line and ``INTERRUPTED`` (no traceback);
    what the command keeps of an interrupted run is its own business (``evaluate`` keeps the
    complete missions, ``train`` a resumable checkpoint). SIGTERM (``kill``, a job scheduler's
    stop) takes the same path: without it the command died at once and left its spawned worker
    processes flying, a core each, with no one to read their results."""
    def wrap(fn: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(fn)
        def run(*args: Any, **kwargs: Any) -> int:
            main = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt) if main else None
            try:
                return fn(*args, **kwargs)
            except KeyboardInterrupt:
                print(f"{name}: interrupted", file=sys.stderr)
                return INTERRUPTED
            finally:
                if main:
                    signal.signal(signal.SIGTERM, previous)
        return run
    return wrap


def exit_soon_if_interrupted(code: int, after_s: float = 3.0) -> None:
    """A command's script entry, after an interrupted run (``INTERRUPTED``): the process ends
    through the interpreter's exit as usual, but at the latest ``after_s`` later (a daemon thread,
    ``os._exit``, the streams flushed). Why: in CI the interrupted evaluation had written its run
    and its one line and then never exited (twice, in fresh clones inside the whole suite; not
    alone, not reproduced): the exit's hooks join the worker pool's threads and processes.
    Everything the command keeps is written before ``main`` returns."""
    if code != INTERRUPTED:
        return
    import os
    import time

    def stop() -> None:
        time.sleep(after_s)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)

    threading.Thread(target=stop, name="exit-soon", daemon=True).start()


def run_command(main: Callable[[], int]) -> NoReturn:
    """The script entry of an :func:`interruptible` command (``python -m experiments.<name>`` and
    its console script): ``sys.exit(main())``, the exit after an interrupted run bounded by
    :func:`exit_soon_if_interrupted`. Not for tests, which call ``main`` in-process."""
    code = main()
    exit_soon_if_interrupted(code)
    sys.exit(code)


def _terminate_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt("SIGTERM")
