#!/usr/bin/env python3
"""Instructions per pixel of a still frame, per filter, counted by valgrind's cachegrind:
exact and repeatable where times on a shared 2-core machine wander by a third from run to
run, so a change to a filter's inner loops can be judged by what it removes. Written to
report/instructions.md (and printed).

  python3 tools/instructions.py [--out report/instructions.md] [--frames 10]   # needs valgrind
  python3 tools/instructions.py --exe OLD/still_frames --out /tmp/old.md       # another build's

Each filter renders the frames bench's views (`examples/still_frames.rs`: a 60-degree 320x180
view of a 1024^2 noise cube, ahead and into a cube corner) on one thread, once with no frame
and once with N frames; the difference over N x 57600 pixels is the cost of a pixel, the
sampler's build and the lens's Jacobians left out. Instructions are not time: divisions,
square roots and mispredicted branches cost more than their count, so the table gives both
counts and the ratio to bilinear, and the report's timed ratios stay the goal's measure.
"""
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXE = os.path.join(ROOT, "target", "release", "examples", "still_frames")
if "--exe" in sys.argv:
    EXE = os.path.abspath(sys.argv[sys.argv.index("--exe") + 1])
PIXELS = 320 * 180


def instructions(args):
    """Instructions the example executes with `args` on one thread."""
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    r = subprocess.run(
        ["valgrind", "--tool=cachegrind", "--cache-sim=no", "--cachegrind-out-file=/dev/null",
         EXE] + args,
        capture_output=True, text=True, env=env)
    m = re.search(r"I\s+refs:\s+([\d,]+)", r.stderr)
    if r.returncode != 0 or not m:
        sys.exit(f"failed: still_frames {' '.join(args)}\n{r.stderr}")
    return int(m.group(1).replace(",", ""))


def main():
    out_path = os.path.join(ROOT, "report", "instructions.md")
    if "--out" in sys.argv:
        out_path = sys.argv[sys.argv.index("--out") + 1]
    frames = 10
    if "--frames" in sys.argv:
        frames = int(sys.argv[sys.argv.index("--frames") + 1])
    if shutil.which("valgrind") is None:
        sys.exit("valgrind is not on PATH (apt-get install -y valgrind)")
    if "--exe" not in sys.argv:
        subprocess.run(["cargo", "build", "--release", "-q", "--example", "still_frames"],
                       cwd=ROOT, check=True)
    lines = [
        "# Instructions per pixel of a still frame",
        "",
        f"Measured by `python3 tools/instructions.py` (valgrind's cachegrind, one thread, "
        f"{frames} frames of 320x180 less none, the sampler's build left out). Counts, not "
        "times: the report's timed ratios are the goals' measure.",
        "",
        "| view | filter | instructions / pixel | against bilinear |",
        "| --- | --- | ---: | ---: |",
    ]
    for view in ["forward", "corner"]:
        per = {}
        for f in ["bilinear", "trilinear", "ewa"]:
            base = instructions([f, "0", view])
            total = instructions([f, str(frames), view])
            per[f] = (total - base) / (frames * PIXELS)
            lines.append(f"| {view} | {f} | {per[f]:.0f} | {per[f] / per['bilinear']:.2f} |")
            print(lines[-1], flush=True)
    os.makedirs(os.path.dirname(out_path), exist_ok=True)
    tmp = out_path + ".partial"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, out_path)
    print(f"wrote {out_path}")


if __name__ == "__main__":
    main()
