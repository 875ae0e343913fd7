#!/usr/bin/env python3
"""Measures what a render farm's chunking costs: a 48-frame shot rendered once with
`worldproj render`, against the same shot exported with `worldproj farm export --chunk 10`
(5 chunks, and a worlds stage for a shot whose world is rendered from models) and run step by
step with `openjd run`, locally. Both write into fresh folders; the times are wall clock, one
after the other, in one run of this script. Writes report/farm.md.

    python3 tools/farm_overhead.py [SHOT.ron ...]   # default: courtyard_pan and plate1_flyby

Needs openjd (openjd-cli from PyPI): $OPENJD, target/openjd-venv/bin/openjd (.ci/run makes
it) or openjd on PATH.
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORLDPROJ = os.path.join(REPO, "target/release/worldproj")


def find_openjd():
    for c in [os.environ.get("OPENJD"), os.path.join(REPO, "target/openjd-venv/bin/openjd"),
              shutil.which("openjd")]:
        if c and os.path.exists(c):
            return c
    sys.exit("openjd not found: pip install openjd-cli (or run .ci/run, which installs it)")


def timed(cmd):
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
    return time.perf_counter() - t0


def steps_of(template):
    names = []
    in_steps = False
    for line in open(template):
        if line.startswith("steps:"):
            in_steps = True
        elif in_steps and line.startswith("  - name: "):
            names.append(line[len("  - name: "):].strip().strip('"'))
    return names


def measure(shot, openjd, scratch):
    name = os.path.splitext(os.path.basename(shot))[0]
    plain = os.path.join(scratch, name, "plain")
    farm = os.path.join(scratch, name, "farm")
    os.makedirs(os.path.join(scratch, name), exist_ok=True)
    t_plain = timed([WORLDPROJ, "--quiet", "render", shot, "--out", plain, "--no-progress-bar"])
    template = os.path.join(scratch, name, "job.yaml")
    subprocess.run([WORLDPROJ, "--quiet", "farm", "export", shot, "--out", template,
                    "--chunk", "10"], check=True)
    steps = steps_of(template)
    t0 = time.perf_counter()
    for step in steps:
        timed([openjd, "run", template, "--step", step,
               "-p", f"Worldproj={WORLDPROJ}",
               "-p", f"SceneDir={os.path.dirname(os.path.abspath(shot))}",
               "-p", f"OutputRoot={farm}"])
    t_farm = time.perf_counter() - t0
    frames = len([f for f in os.listdir(plain) if f.endswith(".exr")])
    farm_frames = len([f for f in os.listdir(os.path.join(farm, name)) if f.endswith(".exr")])
    if frames != farm_frames:
        sys.exit(f"{shot}: {frames} plain frames, {farm_frames} from the farm job")
    return name, frames, len(steps), t_plain, t_farm


def main():
    if not os.path.exists(WORLDPROJ):
        subprocess.run(["cargo", "build", "--release"], cwd=REPO, check=True)
    openjd = find_openjd()
    shots = sys.argv[1:] or [os.path.join(REPO, "shots/courtyard_pan.ron"),
                             os.path.join(REPO, "shots/plate1_flyby.ron")]
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        for shot in shots:
            rows.append(measure(shot, openjd, scratch))
    version = subprocess.run([openjd, "--version"], capture_output=True, text=True).stdout.strip()
    lines = [
        "# Farm jobs: the cost of chunking",
        "",
        f"Written by `python3 tools/farm_overhead.py` on {os.cpu_count()} cores, with "
        f"{version or 'openjd'}. Each shot is rendered once with `worldproj render` into a "
        "fresh folder, then exported with `worldproj farm export --chunk 10` and run step by "
        "step with `openjd run` (each chunk a new worldproj process that loads the shot, its "
        "world and models, and skips nothing: the folder is fresh). Wall clock, one after the "
        "other.",
        "",
        "| shot | frames | steps | plain render | openjd run of the job | overhead |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, frames, steps, tp, tf in rows:
        lines.append(f"| {name} | {frames} | {steps} | {tp:.1f} s | {tf:.1f} s | "
                     f"{(tf / tp - 1) * 100:+.0f}% |")
    out = os.path.join(REPO, "report/farm.md")
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
