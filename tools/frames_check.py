#!/usr/bin/env python3
"""Renders a fixed set of frames and conversions with two worldproj binaries and compares them
pixel for pixel: the check that a restructure changed no output.

  python3 tools/frames_check.py OLD_BINARY NEW_BINARY [--quick]

Both binaries run the same commands (every shipped shot: the background shots with every
filter, with and without planning and motion blur, the shots with objects, worlds from
models, a world sequence and the reel; conversions between projections with every filter; a prepared world
read in part) in two temporary folders. Every output image is then compared with
`NEW_BINARY compare` (decoded pixels) and byte for byte, the settings fingerprint's value
masked (its form may change; every channel, a layered frame's too, and every other attribute
counts): the line per file gives the largest absolute difference and whether the bytes are
the same, and the exit code is non-zero if any differ.

To check a change against the last commit:

  git worktree add /tmp/wp-old HEAD && (cd /tmp/wp-old && cargo build --release -q)
  cargo build --release -q
  python3 tools/frames_check.py /tmp/wp-old/target/release/worldproj target/release/worldproj
"""
import os
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent


def commands(quick):
    shots = ROOT / "shots"
    hdri = ROOT / "assets" / "hdri"
    frames = "1,24" if quick else "1,13,24,48"
    cmds = []
    for filt in ["nearest", "bilinear", "trilinear", "ewa"]:
        cmds.append(["render", shots / "courtyard_pan.ron", "--frames", frames,
                     "--filter", filt, "--out", f"pan_{filt}"])
    cmds.append(["render", shots / "courtyard_pan.ron", "--frames", "30", "--filter", "ewa",
                 "--no-plan", "--out", "pan_noplan"])
    cmds.append(["render", shots / "dome_sunset.ron", "--frames", "1,20", "--out", "dome"])
    cmds.append(["render", shots / "omnimax_sky.ron", "--frames", "1" if quick else "1,12",
                 "--out", "omni"])
    cmds.append(["render", shots / "whip_pan.ron", "--frames", "3,7", "--out", "whip"])
    cmds.append(["render", shots / "whip_pan.ron", "--frames", "7", "--filter", "bilinear",
                 "--out", "whip_bil"])
    cmds.append(["render", shots / "whip_pan.ron", "--frames", "7", "--no-motion-blur",
                 "--out", "whip_still"])
    # Shots with objects (their frames' colour, which composites the objects' colour and alpha
    # over the background), worlds from models, world sequences, a reel.
    cmds.append(["render", shots / "courtyard_objects.ron", "--frames", "1,12", "--out", "objects"])
    cmds.append(["render", shots / "courtyard_objects.ron", "--frames", "12", "--no-motion-blur",
                 "--out", "objects_still"])
    cmds.append(["render", shots / "chrome_suzanne.ron", "--frames", "1", "--out", "chrome"])
    cmds.append(["render", shots / "chrome_robot.ron", "--frames", "9", "--out", "robot"])
    cmds.append(["render", shots / "glass.ron", "--frames", "1" if quick else "1,12", "--out", "glass"])
    cmds.append(["render", shots / "plate4_spheres.ron", "--out", "plate4"])
    cmds.append(["render", shots / "plate1_flyby.ron", "--frames", "1" if quick else "1,24",
                 "--out", "plate1"])
    cmds.append(["render", shots / "scene_world.ron", "--frames", "1,13", "--out", "scene"])
    cmds.append(["render", shots / "timelapse_sky.ron", "--frames", "1,5", "--out", "timelapse"])
    cmds.append(["render", shots / "reel.ron", "--out", "reel"])
    for filt in ["bilinear", "ewa"]:
        cmds.append(["convert", hdri / "courtyard.exr", f"cube_{filt}.exr", "--to", "cube",
                     "--size", "64", "--filter", filt])
        cmds.append(["convert", hdri / "courtyard.exr", f"cube256_{filt}.exr", "--to", "cube",
                     "--size", "256", "--filter", filt, "--layout", "hcross"])
        cmds.append(["convert", hdri / "sunset.exr", f"half_{filt}.exr", "--to", "half-cube",
                     "--size", "128", "--filter", filt])
        cmds.append(["convert", f"half_{filt}.exr", f"back_{filt}.exr", "--to", "equirect",
                     "--width", "512", "--filter", filt, "--below-horizon", "extend"])
        cmds.append(["convert", hdri / "courtyard.exr", f"fish_{filt}.exr", "--to", "fisheye",
                     "--lens", "equisolid", "--fov", "200", "--width", "256",
                     "--filter", filt, "--yaw", "30", "--pitch", "20"])
        cmds.append(["convert", hdri / "courtyard.exr", f"omni_{filt}.exr", "--to", "omnimax",
                     "--width", "300", "--filter", filt])
        cmds.append(["convert", hdri / "sunset.exr", f"merc_{filt}.exr", "--to", "mercator",
                     "--width", "256", "--filter", filt])
    for filt in ["nearest", "trilinear"]:
        cmds.append(["convert", hdri / "courtyard.exr", f"persp_{filt}.exr", "--to",
                     "perspective", "--fov", "80", "--width", "320", "--height", "180",
                     "--filter", filt, "--yaw", "-50"])
    cmds.append(["prepare", hdri / "courtyard.exr", "prep.exr", "--size", "256"])
    return cmds


def run_all(binary, work, quick):
    for c in commands(quick):
        args = [str(a) for a in c]
        r = subprocess.run([binary] + args + (["--no-progress-bar"] if c[0] == "render" else []),
                           cwd=work, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"{binary} {' '.join(args)} failed:\n{r.stderr}")
    # A shot over the prepared world, read in part.
    shot = (ROOT / "shots" / "courtyard_pan.ron").read_text()
    shot = re.sub(r'world: File\([^)]*\)', f'world: File(path: "{work}/prep_px.exr")', shot)
    shot = shot.replace("filter: bilinear", "filter: ewa")
    (work / "prep_shot.ron").write_text(shot)
    r = subprocess.run([binary, "render", "prep_shot.ron", "--frames", "1,40", "--out", "prep_render",
                        "--no-progress-bar"], cwd=work, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{binary} render prep_shot.ron failed:\n{r.stderr}")


def stamp_masked(path):
    """The file's bytes with the value of its `worldproj:settings` attribute (the settings
    fingerprint, whose form may change) zeroed: what is left are the pixels of every channel
    and every other attribute."""
    data = bytearray(path.read_bytes())
    if path.suffix != ".exr":
        return data
    at = data.find(b"worldproj:settings\0")
    if at >= 0:
        at += len(b"worldproj:settings\0")
        at = data.index(b"\0", at) + 1  # the type's name
        size = int.from_bytes(data[at:at + 4], "little")
        data[at + 4:at + 4 + size] = bytes(size)
    return data


def images(work):
    """The frames and conversions written: not the cache's entries, which are named by their
    keys (a change of the key's form renames them; their pixels show in the frames)."""
    return sorted(p.relative_to(work) for p in work.rglob("*")
                  if p.suffix in (".exr", ".png") and p.is_file()
                  and ".worldproj-cache" not in p.parts)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    old, new = (os.path.abspath(a) for a in sys.argv[1:3])
    quick = "--quick" in sys.argv
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        a, b = pathlib.Path(a), pathlib.Path(b)
        run_all(old, a, quick)
        run_all(new, b, quick)
        ia, ib = images(a), images(b)
        if ia != ib:
            sys.exit(f"different files:\n only old: {sorted(set(ia) - set(ib))}\n"
                     f" only new: {sorted(set(ib) - set(ia))}")
        differ = 0
        for rel in ia:
            r = subprocess.run([new, "compare", str(b / rel), str(a / rel)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                sys.exit(f"compare {rel} failed:\n{r.stderr}")
            m = re.search(r"max_abs: (\S+)", r.stdout)
            diff = float(m.group(1))
            # Every channel (an objects frame's layers too) and every attribute but the
            # fingerprint, byte for byte.
            # A prepared world's tiles are written in parallel, in the order they finish, so
            # its bytes vary from run to run of one binary: its pixels are compared alone.
            same_bytes = (rel.name.startswith("prep_") or
                          stamp_masked(a / rel) == stamp_masked(b / rel))
            differ += diff != 0.0 or not same_bytes
            print(f"{'same' if diff == 0.0 else 'DIFFERS'}  max abs {diff:.3g}  "
                  f"{'pixels only' if rel.name.startswith('prep_') else 'bytes same' if same_bytes else 'BYTES DIFFER'}  {rel}")
        print(f"\n{len(ia)} images, {differ} differ")
        sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
