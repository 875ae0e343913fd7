#!/usr/bin/env python3
"""Writes a short image sequence of a sky whose sun moves: a lat-long HDRI turned a little
more each frame (a yaw about the vertical axis), converted by `worldproj convert`, as
Radiance .hdr files (small enough to ship). The shot shots/timelapse_sky.ron reads the
sequence this makes with its defaults:

    python3 tools/sky_sequence.py            # assets/sequences/sunset_turn.NNNN.hdr

Options: --hdri FILE, --out PATTERN (with {frame:04}), --frames N, --turn DEGREES (over the
whole sequence), --width W (height W/2), --worldproj PATH.
"""

import argparse
import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--hdri", default=os.path.join(REPO, "assets/hdri/sunset.exr"))
    ap.add_argument(
        "--out", default=os.path.join(REPO, "assets/sequences/sunset_turn.{frame:04}.hdr")
    )
    ap.add_argument("--frames", type=int, default=12)
    ap.add_argument("--turn", type=float, default=33.0)
    ap.add_argument("--width", type=int, default=256)
    ap.add_argument(
        "--worldproj", default=os.path.join(REPO, "target/release/worldproj")
    )
    a = ap.parse_args()
    if not os.path.exists(a.worldproj):
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    for i in range(a.frames):
        frame = i + 1
        yaw = a.turn * i / max(a.frames - 1, 1)
        out = a.out.replace("{frame:04}", f"{frame:04}").replace("{frame}", str(frame))
        cmd = [
            a.worldproj, "--quiet", "convert", a.hdri, out, "--to", "equirect",
            "--width", str(a.width), "--height", str(a.width // 2),
            "--yaw", f"{yaw:.6f}",
        ]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"frame {frame}: {' '.join(cmd)}\n{r.stderr}")
        print(f"frame {frame}: yaw {yaw:.2f} -> {out}")


if __name__ == "__main__":
    main()
