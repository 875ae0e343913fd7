#!/usr/bin/env python3
"""What two builds of worldproj say about the same bad (and good) lenses and materials, side
by side: each case's first lines of output and exit code, and the cases where they differ.
For a change that must keep the program's words (a restructuring), or show exactly which
words it changes.

  python3 tools/refusals.py OLD_EXE NEW_EXE

Shot cases replace the lens of `shots/omnimax_sky.ron` or the mirror's material of
`shots/courtyard_objects.ron` and run `check`; command-line cases run `convert` on
`assets/hdri/sunset.exr`. Exits 1 when any case differs.
"""
import os
import re
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

LENSES = [
    "Omnimax(tilt: 20)", "Omnimax()", "Omnimax", "Omnimax(tilt: 20, fov: 3)",
    'Omnimax(tilt: "a")', "Omnimax(tilt: 1e400)", "Dome", "Dome()", "Dome(fov: 3)",
    "Perspective(fov: 60)", "Perspective(fov: 60, shift: (0.1, 0.2))",
    "Perspective(fov: 60, shift: (0.1, 0.2), fov: 3)", "Perspective(shift: (0.1, 0.2))",
    "Perspective(fov: 190)", "Perspective(fov: 180)", "Perspective(fov: 0)",
    "Perspective(fov: -5)", "Perspective(fov: 400)", "Perspective(fovv: 60)",
    "Perspective(60)", "Perspective(fov: 60, shift: 1)", "Perspective",
    "Fisheye(fov: 180)", "Fisheye(model: stereographic, fov: 360)",
    "Fisheye(model: orthographic, fov: 181)", "Fisheye(model: rectilinear, fov: 170)",
    "Fisheye(model: bogus, fov: 170)", "Fisheye(fov: 180, tilt: 3)", "Fisheye()",
    "Fish(fov: 3)", "Equirect", "Mercator(max_lat: 80)", '"perspective"', "(fov: 3)",
]

MATERIALS = [
    "5", "Envv(specular: (1.0, 1.0, 1.0))", "Env(speculr: 1)", "Env(7)", '"Env"', "Chrome",
    "Glass(ior: 0.5)", "Env(specular: (1.0, 1.0, 1.0), specular: (1,1,1))",
]

CONVERTS = [
    "--to perspective --fov 200", "--to perspective --fov 0", "--to perspective --fov -3",
    "--to fisheye --lens stereographic --fov 360", "--to fisheye --lens orthographic --fov 181",
    "--to fisheye --fov 400", "--to mercator --max-lat 95", "--to mercator --max-lat 0",
    "--to equirect --fov 60", "--to equirect --lens equisolid",
    "--to dome --width 100 --height 50", "--to omnimax --width 100 --height 50",
    "--to omnimax --tilt 30 --width 40", "--to perspective --shift-x 0.1 --width 64",
    "--to fisheye --shift-y 0.1", "--to cube --fov 60", "--to cube --width 60",
    "--to dome --size 60", "--to half-cube --tilt 3", "--to mercator --width 64",
    "--to fisheye --lens rectilinear --fov 120 --width 64", "--to cylinder",
]


def said(exe, args, tmp):
    r = subprocess.run([exe] + args, capture_output=True, text=True, cwd=tmp)
    text = "\n".join((r.stdout + r.stderr).splitlines()[:4]).replace(tmp, ".")
    text = re.sub(r"in [0-9.]+ s", "in T s", text)
    return f"{text}\n[exit {r.returncode}]"


def cases(tmp):
    """(name, args) of every case, writing the shot files they read into `tmp`."""
    sky = open(os.path.join(ROOT, "shots", "omnimax_sky.ron")).read()
    for i, lens in enumerate(LENSES):
        path = os.path.join(tmp, f"lens{i}.ron")
        with open(path, "w") as f:
            f.write(sky.replace("lens: Omnimax(tilt: 20)", f"lens: {lens}"))
        yield f"lens: {lens}", ["check", path]
    objects = open(os.path.join(ROOT, "shots", "courtyard_objects.ron")).read()
    objects = objects.replace('"../assets', '"' + os.path.join(ROOT, "assets"))
    mirror = "material: Env(specular: (1.0, 1.0, 1.0))"
    assert mirror in objects
    for i, m in enumerate(MATERIALS):
        path = os.path.join(tmp, f"material{i}.ron")
        with open(path, "w") as f:
            f.write(objects.replace(mirror, f"material: {m}", 1))
        yield f"material: {m}", ["check", path]
    sunset = os.path.join(ROOT, "assets", "hdri", "sunset.exr")
    for i, c in enumerate(CONVERTS):
        yield f"convert {c}", ["convert", sunset, os.path.join(tmp, f"o{i}.exr")] + c.split()


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old, new = (os.path.abspath(p) for p in sys.argv[1:])
    differ = 0
    total = 0
    with tempfile.TemporaryDirectory(prefix="refusals-") as tmp:
        for name, args in cases(tmp):
            total += 1
            a, b = said(old, args, tmp), said(new, args, tmp)
            if a != b:
                differ += 1
                print(f"== {name}\n-- old\n{a}\n-- new\n{b}\n")
    print(f"{total} cases, {differ} differ")
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
