"""End a command's process without the interpreter's teardown.

Freeing the modules a run imports (torch, scipy, pandas, Hydra) costs about 0.7 s after the
last line of work, on every command. Nothing of that teardown is needed: every file this suite
writes is closed (and the tables synced) where it is written, and the exit handlers (logging's
flush among them) are run here first. Exceptions other than ``SystemExit`` end the process the
usual way, with their traceback, and so does a process under a profiler or a debugger
(``python -m cProfile`` writes its report after the command returns).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
from collections.abc import Callable
from typing import NoReturn


def run_and_exit(main: Callable[[], int | None]) -> NoReturn:
    """``sys.exit(main())``, then the exit handlers, the standard streams flushed, and
    ``os._exit`` with the same code."""
    try:
        code = main()
    except SystemExit as exc:
        code = exc.code  # type: ignore[assignment]
    if isinstance(code, str):  # sys.exit("message"): printed, exit code 1
        print(code, file=sys.stderr)
        code = 1
    code = 0 if code is None else int(code)
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)  # under a profiler or debugger: let it write its report at the usual exit
    # The interpreter's own order at exit: join the threads and run threading's exit hooks (they
    # wake executors' manager threads, which joblib's exit handler then waits for), then the
    # exit handlers; only the modules' teardown after them is skipped.
    threading._shutdown()  # type: ignore[attr-defined]
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
