#!/usr/bin/env python3
"""Two builds of worldproj timed as whole processes, side by side: runs interleaved (A B A B
...) after a warm-up of each, the CPU time (user + system, from the kernel's accounting of
each finished child) and the wall time of every run, and the ratios B / A pair by pair, so
the figure holds when the machine's speed drifts. Prints the medians, minima and maxima.

  python3 tools/side_by_side.py [--runs 10] OLD_EXE NEW_EXE -- ARGS...

ARGS are the same for both builds (for example `render shots/courtyard_objects.ron --frames
1-6`); `{out}` in them becomes a fresh temporary folder for each run, so no run finds the
previous one's frames. The quotient "new / old" under 1 means the new build is faster.
"""
import os
import statistics
import sys
import tempfile
import time


def run_once(exe, args):
    """CPU and wall seconds of one run of `exe args`; exits on failure."""
    with tempfile.TemporaryDirectory(prefix="side-by-side-") as out:
        argv = [exe] + [a.replace("{out}", out) for a in args]
        start = time.monotonic()
        pid = os.fork()
        if pid == 0:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            try:
                os.execv(argv[0], argv)
            finally:
                os._exit(127)
        _, status, usage = os.wait4(pid, 0)
        wall = time.monotonic() - start
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"failed ({os.waitstatus_to_exitcode(status)}): {' '.join(argv)}")
    return usage.ru_utime + usage.ru_stime, wall


def spread(xs):
    return f"{statistics.median(xs):.3f} (min {min(xs):.3f}, max {max(xs):.3f})"


def main():
    argv = sys.argv[1:]
    runs = 10
    if argv[:1] == ["--runs"]:
        runs = int(argv[1])
        argv = argv[2:]
    if len(argv) < 3 or argv[2] != "--":
        sys.exit(__doc__)
    old, new, args = os.path.abspath(argv[0]), os.path.abspath(argv[1]), argv[3:]
    run_once(old, args)
    run_once(new, args)
    figures = {"old": [], "new": []}
    for _ in range(runs):
        figures["old"].append(run_once(old, args))
        figures["new"].append(run_once(new, args))
    print(f"{runs} pairs, interleaved: worldproj {' '.join(args)}")
    for i, what in enumerate(["cpu s", "wall s"]):
        o = [f[i] for f in figures["old"]]
        n = [f[i] for f in figures["new"]]
        ratios = [b / a for a, b in zip(o, n)]
        print(f"  {what:6}  old {spread(o)}  new {spread(n)}  new / old {spread(ratios)}")


if __name__ == "__main__":
    main()
