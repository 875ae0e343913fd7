#!/usr/bin/env python3
"""Measures diffuse keys on a shot: the error of diffuse maps made every N frames
(N = 1, 2, 5, 10, 20) and interpolated (linear and cubic) against a map made from every
frame's own world, the whole shot's time for each N, and a plot of one against the other.

    python3 tools/diffuse_keys.py SHOT.ron [--out DIR]     # DIR/keys.md, DIR/keys.png

It runs `worldproj report --only keys --shot SHOT --out DIR` (building worldproj first if
needed); with shots/plate1_flyby.ron and `--update` instead of `--out`, that is the committed
report/keys.md. The shot's world must change (a Scene whose objects or centre move).
"""

import argparse
import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("shot")
    ap.add_argument("--out", default=os.path.join(REPO, "out/keys"))
    ap.add_argument(
        "--worldproj", default=os.path.join(REPO, "target/release/worldproj")
    )
    a = ap.parse_args()
    if not os.path.exists(a.worldproj):
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    cmd = [a.worldproj, "report", "--only", "keys", "--shot", a.shot, "--out", a.out]
    sys.exit(subprocess.run(cmd).returncode)


if __name__ == "__main__":
    main()
