#!/usr/bin/env python3
"""Whole-process figures that docs/methods.md quotes, measured side by side in one run, written to
report/measure.md (and printed).

  python3 tools/measure.py [--out report/measure.md]   # builds release; needs ffmpeg on PATH

1. Conversion time, worldproj against ffmpeg's v360, on the same files in the same run (runs
   interleaved, median of REPS): 1024x512 equirect -> 6 x 256^2 cube (c6x1) and back.
2. The minified conversion of step 4's goal, equirect -> 64^2 cube, EWA against bilinear,
   whole processes (EXR decode, bake, render, encode), interleaved.
3. Round-trip error of equirect -> cube -> equirect (worldproj compare, linear and tone-mapped).
4. Frames per second of the default shot; the motion-blurred shot with and without its blur.
"""
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WP = os.path.join(ROOT, "target", "release", "worldproj")
HDRI = os.path.join(ROOT, "assets", "hdri", "courtyard.exr")
REPS = int(os.environ.get("REPS", "9"))


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    return r


def timed(cmds):
    """Runs each command REPS times, interleaved; returns the median seconds of each."""
    times = [[] for _ in cmds]
    for c in cmds:
        run(c)  # warm the file cache
    for _ in range(REPS):
        for i, c in enumerate(cmds):
            t0 = time.perf_counter()
            run(c)
            times[i].append(time.perf_counter() - t0)
    return [statistics.median(t) for t in times]


def render_summary(args):
    r = run([WP, "render"] + args + ["--no-progress-bar"])
    m = re.search(r"rendered (\d+) frames? .* in ([\d.]+) s on \d+ threads?, ([\d.]+) megapixels/s", r.stderr)
    return int(m.group(1)), float(m.group(2)), float(m.group(3))


def main():
    out_path = os.path.join(ROOT, "report", "measure.md")
    if "--out" in sys.argv:
        out_path = sys.argv[sys.argv.index("--out") + 1]
    subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    if shutil.which("ffmpeg") is None:
        sys.exit("ffmpeg is needed for the side-by-side figures (apt-get install ffmpeg)")
    ffv = " ".join(run(["ffmpeg", "-hide_banner", "-version"]).stdout.split()[:3])
    t = tempfile.mkdtemp()
    p = lambda n: os.path.join(t, n)
    ff = ["ffmpeg", "-hide_banner", "-loglevel", "error", "-y", "-i"]
    ff_out = ["-pix_fmt", "gbrpf32le", "-compression", "rle"]
    lines = []
    say = lambda s="": lines.append(s)

    say("# Whole-process figures")
    say()
    say(f"Measured by `python3 tools/measure.py` on {os.cpu_count()} cores ({ffv}); "
        f"commands interleaved, {REPS} runs each after a warm-up, medians. Times are whole "
        "processes: start-up, EXR decode, resampling and EXR encode (both tools write 32-bit "
        "float RLE).")
    say()
    wp_e2c = [WP, "convert", HDRI, p("wp_cube.exr"), "--to", "cube", "--size", "256", "--layout", "c6x1", "--filter", "bilinear"]
    ff_e2c = ff + [HDRI, "-vf", "v360=e:c6x1:w=1536:h=256"] + ff_out + [p("ff_cube.exr")]
    wp_c2e = [WP, "convert", p("wp_cube.exr"), p("wp_back.exr"), "--to", "equirect", "--width", "1024", "--height", "512", "--filter", "bilinear"]
    ff_c2e = ff + [p("ff_cube.exr"), "-vf", "v360=c6x1:e:w=1024:h=512"] + ff_out + [p("ff_back.exr")]
    run(wp_e2c)
    run(ff_e2c)
    a, b = timed([wp_e2c, ff_e2c])
    c, d = timed([wp_c2e, ff_c2e])
    say("| conversion (whole process, EXR in and out, bilinear) | worldproj | ffmpeg v360 | ratio |")
    say("| --- | ---: | ---: | ---: |")
    say(f"| 1024x512 equirect -> 6x256^2 cube (c6x1) | {a*1000:.0f} ms | {b*1000:.0f} ms | {a/b:.2f} |")
    say(f"| 6x256^2 cube -> 1024x512 equirect | {c*1000:.0f} ms | {d*1000:.0f} ms | {c/d:.2f} |")
    say()

    mini = lambda f: [WP, "convert", HDRI, p(f"mini_{f}.exr"), "--to", "cube", "--size", "64", "--filter", f]
    e, bl = timed([mini("ewa"), mini("bilinear")])
    say("| minified conversion, whole process | ewa | bilinear | ratio (goal: at most 2.5) |")
    say("| --- | ---: | ---: | ---: |")
    say(f"| 1024x512 equirect -> 6x64^2 cube (c6x1) | {e*1000:.0f} ms | {bl*1000:.0f} ms | {e/bl:.2f} |")
    say()

    # A cube with twice the face edge, to show how much of the loss is resolution.
    run([WP, "convert", HDRI, p("wp_cube512.exr"), "--to", "cube", "--size", "512", "--filter", "bilinear"])
    run([WP, "convert", p("wp_cube512.exr"), p("wp_back512.exr"), "--to", "equirect", "--width", "1024", "--height", "512", "--filter", "bilinear"])
    say("| round trip equirect -> cube -> equirect (bilinear both ways) | rel. RMSE | PSNR | mean abs | max abs |")
    say("| --- | ---: | ---: | ---: | ---: |")
    for back, size in [(p("wp_back.exr"), 256), (p("wp_back512.exr"), 512)]:
        for label, tm in [("linear", []), ("Reinhard tone-mapped", ["--tonemap", "reinhard"])]:
            out = run([WP, "compare", back, HDRI] + tm).stdout
            f = dict(re.findall(r"(\w+): (\S+)", out))
            say(f"| cube {size}^2, {label} | {float(f['rel_rmse']):.4f} | {float(f['psnr']):.1f} dB | {float(f['mean_abs']):.4f} | {float(f['max_abs']):.3f} |")
    say()

    shots = os.path.join(ROOT, "shots")
    default = os.path.join(shots, "courtyard_objects.ron")
    res = "x".join(re.search(r"resolution: \((\d+), (\d+)\)", open(default).read()).groups())
    frames, secs, mps = render_summary([default, "--out", p("default")])
    say(f"- default shot (shots/courtyard_objects.ron, {res}, three near objects over an EWA background, "
        f"180-degree shutter, layered EXR + PNG preview per frame): "
        f"{frames} frames in {secs:.2f} s = {frames/secs:.1f} frames/s ({mps:.2f} megapixels/s).")
    frames, secs, mps = render_summary([os.path.join(shots, "courtyard_pan.ron"), "--out", p("pan")])
    say(f"- background-only pan (shots/courtyard_pan.ron, 640x360, bilinear, EXR + PNG preview per frame): "
        f"{frames} frames in {secs:.2f} s = {frames/secs:.1f} frames/s ({mps:.1f} megapixels/s).")
    whip = os.path.join(shots, "whip_pan.ron")
    n1, s1, _ = render_summary([whip, "--out", p("whip")])
    n2, s2, _ = render_summary([whip, "--out", p("whip_still"), "--no-motion-blur"])
    say(f"- motion-blurred shot (shots/whip_pan.ron, 640x360, EWA): {n1} frames in {s1:.2f} s "
        f"with its shutter, {s2:.2f} s with --no-motion-blur ({s1/s2:.1f}x).")
    shutil.rmtree(t)
    text = "\n".join(lines) + "\n"
    print(text)
    tmp = out_path + ".partial"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, out_path)
    print(f"wrote {out_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
