"""The exit status of every ``aomj`` command, in one place."""

from __future__ import annotations

EXIT_OK = 0
#: no solution found, a replay that misses the goal, or bench runs that raised
EXIT_FAILED = 1
#: bad input, or an output that could not be written: one line on stderr naming the file, the
#: field and the fix
EXIT_USAGE = 2
EXIT_SIGINT = 130
EXIT_SIGTERM = 143

EPILOG = (
    "exit status: 0 success; 1 no solution (plan), a replay that misses the goal or hits an "
    "obstacle (replay), runs that raised (bench); 2 bad input, or an output that could not be "
    "written (one line naming the file, field and fix; --debug shows the traceback); 130 after Ctrl-C and 143 after SIGTERM, with the best "
    "trajectory so far, the recording and every finished run written"
)
