#!/usr/bin/env python3
"""Step 12's peer: Blender Cycles on the visibility-only scene of `validation::paths`
(a Lambertian ball 0.3 m from a mirror ball in the courtyard HDRI), side by side with
worldproj. Writes report/cycles.md.

    python3 tools/cycles.py [--worldproj target/release/worldproj] [--blender blender]
    python3 tools/cycles.py --case catcher      # the shadow on a catcher: report/cycles_catcher.md

Cycles renders with diffuse bounces 0 and glossy bounces 2: a diffuse surface takes the
world's light where nothing blocks it (its direct light, the environment sampled with MIS),
and the mirror sees the other ball, which is worldproj's model (`light_paths: (bounces: 2,
occlusion: true)`). Where the models still differ: Cycles' spheres are meshes (256 x 128
segments, smooth shaded), its pixel filter is Blackman-Harris 1.5 pixels wide, and it samples
the HDRI where worldproj filters it. The truth is Cycles at many samples; errors are over the
pixels the two balls cover whole (worldproj's alpha 1), Reinhard-toned. Blender is not in CI:
this is a report, not a test.

`--case catcher` is the same two balls standing on a diffuse ground, the camera looking down
at their shadows, and compares the shadow ratio: worldproj's `shadow.R/G/B` layer (the ground
a `Catcher`) against Cycles' ground rendered with the balls and without them, the ratio of
the two (one Blender process, the same seed, so their noise is shared), over the ground's
pixels that no ball covers. With diffuse bounces 0 the ground takes the world's light where
nothing blocks it, as worldproj's catcher does; Cycles' own shadow-catcher pass would add the
light the balls reflect onto the ground, which worldproj's model leaves out.
"""

import argparse
import json
import math
import os
import re
import struct
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
W, H, FOV = 192, 96, 40.0
# The catcher case's camera: raised and pitched down at the balls' shadows.
CAMERA_HEIGHT, CAMERA_PITCH = 0.6, -14.0

BLENDER_SCRIPT = f"CAMERA_HEIGHT, CAMERA_PITCH = {CAMERA_HEIGHT}, {CAMERA_PITCH}\n" + r'''
import bpy, sys, math
argv = sys.argv[sys.argv.index("--") + 1:]
hdri, out, samples, w, h, fov = argv[0], argv[1], int(argv[2]), int(argv[3]), int(argv[4]), float(argv[5])
catcher = len(argv) > 6 and argv[6] == "catcher"
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.cycles.use_adaptive_sampling = False
scene.cycles.use_denoising = False
scene.cycles.max_bounces = 2
scene.cycles.diffuse_bounces = 0
scene.cycles.glossy_bounces = 2
scene.cycles.transmission_bounces = 0
scene.cycles.transparent_max_bounces = 0
scene.cycles.volume_bounces = 0
scene.cycles.caustics_reflective = True
scene.cycles.sample_clamp_direct = 0
scene.cycles.sample_clamp_indirect = 0
scene.cycles.seed = 1
scene.render.resolution_x, scene.render.resolution_y = w, h
scene.render.resolution_percentage = 100
scene.view_settings.view_transform = "Standard"
scene.render.image_settings.file_format = "OPEN_EXR"
scene.render.image_settings.color_depth = "32"
scene.render.filepath = out
# The world: worldproj's +Y up, -Z forward is Blender's +Z up, +Y forward; the HDRI turned
# so that its centre column is seen along +Y (worldproj's -Z).
world = bpy.data.worlds.new("w")
scene.world = world
world.use_nodes = True
nt = world.node_tree
env = nt.nodes.new("ShaderNodeTexEnvironment")
env.image = bpy.data.images.load(hdri)
env.interpolation = "Linear"
coord = nt.nodes.new("ShaderNodeTexCoord")
mapping = nt.nodes.new("ShaderNodeMapping")
mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(-90.0))
nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
nt.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
nt.links.new(env.outputs["Color"], nt.nodes["Background"].inputs["Color"])
def ball(name, centre, shader, colour):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=128, radius=0.5, location=centre)
    o = bpy.context.active_object
    o.name = name
    bpy.ops.object.shade_smooth()
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    mt = m.node_tree
    out_node = mt.nodes["Material Output"]
    for n in list(mt.nodes):
        if n != out_node:
            mt.nodes.remove(n)
    s = mt.nodes.new(shader)
    s.inputs["Color"].default_value = colour
    if shader == "ShaderNodeBsdfGlossy":
        s.inputs["Roughness"].default_value = 0.0
    mt.links.new(s.outputs["BSDF"], out_node.inputs["Surface"])
    o.data.materials.append(m)
# worldproj (x, y, z) is Blender (x, -z, y).
ball("mirror", (-0.65, 4.0, 0.0), "ShaderNodeBsdfGlossy", (1, 1, 1, 1))
ball("matte", (0.65, 4.0, 0.0), "ShaderNodeBsdfDiffuse", (0.8, 0.8, 0.8, 1))
cam_data = bpy.data.cameras.new("cam")
cam_data.sensor_fit = "HORIZONTAL"
cam_data.angle = math.radians(fov)
cam = bpy.data.objects.new("cam", cam_data)
cam.location = (0.0, 0.0, CAMERA_HEIGHT if catcher else 0.0)
cam.rotation_euler = (math.radians(90.0 + (CAMERA_PITCH if catcher else 0.0)), 0.0, 0.0)
scene.collection.objects.link(cam)
scene.camera = cam
if catcher:
    # The ground: worldproj's plane y = -0.5 is Blender's z = -0.5, a diffuse 0.8.
    bpy.ops.mesh.primitive_plane_add(size=40.0, location=(0.0, 0.0, -0.5))
    g = bpy.context.active_object
    m = bpy.data.materials.new("ground")
    m.use_nodes = True
    m.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1)
    m.node_tree.nodes["Principled BSDF"].inputs["Specular"].default_value = 0.0
    m.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 1.0
    g.data.materials.append(m)
    bpy.ops.render.render(write_still=True)
    # The same ground without the balls: the ratio of the two is the shadow.
    for name in ("mirror", "matte"):
        bpy.data.objects[name].hide_render = True
    scene.render.filepath = out.replace(".exr", ".open.exr")
    bpy.ops.render.render(write_still=True)
else:
    bpy.ops.render.render(write_still=True)
'''

SHOT = '''Shot(
    name: "cycles_case",
    world: File(path: {hdri}, projection: equirect),
    camera: (lens: Perspective(fov: {fov}), keys: [(frame: 1, position: (0.0, 0.0, 0.0))]),
    resolution: ({w}, {h}),
    frames: (1, 1),
    output: {out},
    exr: (half: false),
    objects: [
        (name: "mirror", shape: Sphere(radius: 0.5), material: Env(specular: (1.0, 1.0, 1.0)),
         keys: [(frame: 1, position: (-0.65, 0.0, -4.0))]),
        (name: "matte", shape: Sphere(radius: 0.5), material: Env(diffuse: (0.8, 0.8, 0.8)),
         keys: [(frame: 1, position: (0.65, 0.0, -4.0))]),
    ],
)
'''

CATCHER_SHOT = '''Shot(
    name: "cycles_catcher",
    world: File(path: {hdri}, projection: equirect),
    camera: (lens: Perspective(fov: {fov}), keys: [(frame: 1, position: (0.0, {height}, 0.0), pitch: {pitch})]),
    resolution: ({w}, {h}),
    frames: (1, 1),
    output: {out},
    exr: (half: false),
    objects: [
        (name: "ground", shape: Plane(size: (40.0, 40.0)), material: Catcher,
         keys: [(frame: 1, position: (0.0, -0.5, 0.0))]),
        (name: "mirror", shape: Sphere(radius: 0.5), material: Env(specular: (1.0, 1.0, 1.0)),
         keys: [(frame: 1, position: (-0.65, 0.0, -4.0))]),
        (name: "matte", shape: Sphere(radius: 0.5), material: Env(diffuse: (0.8, 0.8, 0.8)),
         keys: [(frame: 1, position: (0.65, 0.0, -4.0))]),
    ],
)
'''


def read_exr(path, alpha=False, layer=None):
    """An EXR's R, G, B (and A) as flat float lists, decoded by ffmpeg. Both files hold an
    alpha channel, and are read with it: ffmpeg's conversion to a format without alpha
    clamps to [0, 1]."""
    fmt = "gbrapf32le"
    pick = ["-layer", layer] if layer else []
    raw = subprocess.run(
        ["ffmpeg", "-loglevel", "error", *pick, "-i", path, "-f", "rawvideo", "-pix_fmt", fmt, "-"],
        check=True,
        capture_output=True,
    ).stdout
    n = W * H
    planes = [struct.unpack(f"<{n}f", raw[k * 4 * n:(k + 1) * 4 * n]) for k in range(4)]
    g, b, r = planes[0], planes[1], planes[2]
    return (r, g, b, planes[3]) if alpha else (r, g, b)


def psnr(img, ref, mask):
    tone = lambda c: c / (1.0 + c)
    se, n = 0.0, 0
    for i in range(W * H):
        if not mask[i]:
            continue
        se += sum((tone(img[c][i]) - tone(ref[c][i])) ** 2 for c in range(3)) / 3.0
        n += 1
    return 10.0 * math.log10(n / se) if se > 0 else float("inf")


def cycles(blender, hdri, out, samples, case="visibility"):
    """Renders with Cycles; returns (whole-process seconds, Cycles' own render seconds, all
    its renders)."""
    script = os.path.join(os.path.dirname(out), "scene.py")
    with open(script, "w") as f:
        f.write(BLENDER_SCRIPT)
    t0 = time.perf_counter()
    p = subprocess.run(
        [blender, "-b", "--factory-startup", "-noaudio", "-P", script, "--",
         hdri, out, str(samples), str(W), str(H), str(FOV), case],
        capture_output=True, text=True,
    )
    wall = time.perf_counter() - t0
    if p.returncode != 0 or not os.path.exists(out):
        sys.exit(f"blender failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    m = re.findall(r"Time: (\d+):(\d+\.\d+)", p.stdout)
    own = sum(int(a) * 60 + float(b) for a, b in m) if m else float("nan")
    return wall, own


def median(v):
    """The median of a list of numbers (the mean of the middle two for an even count)."""
    v = sorted(v)
    return 0.5 * (v[(len(v) - 1) // 2] + v[len(v) // 2])


def interleaved(a, shot, ours_exr, hdri, tmp, samples, case):
    """The runs interleaved: worldproj's whole process, then Cycles at each sample count
    (into tmp/cycles{s}.exr), --runs times over. Returns worldproj's times and, per count,
    Cycles' whole-process and own render times."""
    ours_times, walls, owns = [], {s: [] for s in samples}, {s: [] for s in samples}
    for _ in range(a.runs):
        if os.path.exists(ours_exr):
            os.remove(ours_exr)
        t0 = time.perf_counter()
        subprocess.run([a.worldproj, "render", shot, "--quiet"], check=True, capture_output=True)
        ours_times.append(time.perf_counter() - t0)
        for s in samples:
            out = os.path.join(tmp, f"cycles{s}.exr")
            if os.path.exists(out):
                os.remove(out)
            wall, own = cycles(a.blender, hdri, out, s, case)
            walls[s].append(wall)
            owns[s].append(own)
    return ours_times, walls, owns


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--worldproj", default=os.path.join(REPO, "target/release/worldproj"))
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--truth", type=int, default=2048)
    ap.add_argument("--samples", default="16,64,256")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--case", choices=["visibility", "catcher"], default="visibility")
    a = ap.parse_args()
    if a.case == "catcher":
        return catcher(a)
    hdri = os.path.join(REPO, "assets/hdri/courtyard.exr")
    tmp = tempfile.mkdtemp(prefix="wp-cycles-")
    # worldproj, whole processes, the fastest of --runs.
    shot = os.path.join(tmp, "case.ron")
    ours_exr = os.path.join(tmp, "ours.exr")
    with open(shot, "w") as f:
        f.write(SHOT.format(hdri=json.dumps(hdri), fov=FOV, w=W, h=H, out=json.dumps(ours_exr)))
    truth_exr = os.path.join(tmp, "truth.exr")
    truth_wall, truth_own = cycles(a.blender, hdri, truth_exr, a.truth)
    truth = read_exr(truth_exr)
    samples = [int(x) for x in a.samples.split(",")]
    ours_times, walls, owns = interleaved(a, shot, ours_exr, hdri, tmp, samples, "visibility")
    ours = read_exr(ours_exr, alpha=True)
    mask = [ours[3][i] >= 0.999 for i in range(W * H)]
    rows = []
    for s in samples:
        p = psnr(read_exr(os.path.join(tmp, f"cycles{s}.exr")), truth, mask)
        ratio = median([o / w for o, w in zip(ours_times, walls[s])])
        rows.append((f"Cycles, {s} samples", median(walls[s]), median(owns[s]), p, ratio))
    ours_psnr = psnr(ours[:3], truth, mask)
    covered = sum(mask)
    md = [
        "# Cycles against worldproj: the visibility-only scene",
        "",
        "Written by `python3 tools/cycles.py` (Blender 3.4 installed; not in CI). The scene of "
        "`validation::paths::mirror_beside_matte`: a Lambertian ball (0.8) 0.3 m from a mirror "
        f"ball in the courtyard HDRI, {W}x{H}, a {FOV:.0f}-degree lens. Cycles renders it with "
        "diffuse bounces 0 and glossy bounces 2 (a diffuse surface lit by the world where "
        "nothing blocks it, the mirror seeing the other ball): worldproj's model, "
        "`light_paths: (bounces: 2, occlusion: true)`. The truth is Cycles at "
        f"{a.truth} samples ({truth_own:.1f} s of rendering). PSNR after Reinhard's c / (1 + c) "
        f"over the {covered} pixels the balls cover whole. Times are whole processes on this "
        f"2-core machine, medians of {a.runs} runs interleaved; Cycles' own render time (Blender's "
        "\"Time:\") beside it.",
        "",
        "Where the models differ: Cycles' balls are meshes (256 x 128 segments, smooth shaded), "
        "its pixel filter is Blackman-Harris 1.5 pixels wide, and it samples the HDRI as a light "
        "where worldproj filters it (EWA) and sums its texels for D; a ball's own diffuse light "
        "reflected by the other (which Cycles leaves out here with diffuse bounces 0) is in "
        "neither.",
        "",
        "| renderer | process time | render time | PSNR against the truth | worldproj's time over this |",
        "| --- | --- | --- | --- | --- |",
        f"| worldproj, `light_paths: (bounces: 2, occlusion: true)` | {median(ours_times):.2f} s | | {ours_psnr:.1f} dB | 1 |",
    ]
    for name, wall, own, p, ratio in rows:
        md.append(f"| {name} | {wall:.2f} s | {own:.2f} s | {p:.1f} dB | {ratio:.3f} |")
    c64 = next((r for r in rows if r[0].endswith(" 64 samples")), None)
    if c64:
        md += [
            "",
            f"Cycles at 64 samples: {c64[3]:.1f} dB in {c64[1]:.2f} s; worldproj "
            f"{ours_psnr:.1f} dB in {median(ours_times):.2f} s, {c64[4]:.3f} of its time, "
            "the median of the runs' pair-by-pair ratios (the goal: its error in at most a "
            "tenth of its time). Against Cycles' own render time alone (no start-up, no scene "
            f"build), worldproj's whole process is {median(ours_times) / c64[2]:.2f} of it.",
        ]
    text = "\n".join(md) + "\n"
    with open(os.path.join(REPO, "report/cycles.md"), "w") as f:
        f.write(text)
    print(text)


def ground_pixels():
    """The pixels whose centre ray meets the catcher case's ground (y = -0.5 within its
    40 m), by the camera's own geometry: a pinhole at (0, CAMERA_HEIGHT, 0) pitched by
    CAMERA_PITCH, the lens FOV across."""
    t = math.tan(math.radians(FOV) / 2.0)
    p = math.radians(CAMERA_PITCH)
    out = []
    for y in range(H):
        for x in range(W):
            u = (2.0 * (x + 0.5) / W - 1.0) * t
            v = (1.0 - 2.0 * (y + 0.5) / H) * t * H / W
            # Camera space (u, v, -1), turned by the pitch about +X (negative: down).
            dy = v * math.cos(p) + math.sin(p)
            dz = v * math.sin(p) - math.cos(p)
            if dy >= 0.0:
                out.append(False)
                continue
            s = (-0.5 - CAMERA_HEIGHT) / dy
            out.append(abs(u * s) <= 20.0 and abs(dz * s) <= 20.0)
    return out


def catcher(a):
    """The shadow on a diffuse ground: worldproj's shadow layer against Cycles' ratio of the
    ground with and without the balls; writes report/cycles_catcher.md."""
    hdri = os.path.join(REPO, "assets/hdri/courtyard.exr")
    tmp = tempfile.mkdtemp(prefix="wp-cycles-catcher-")
    shot = os.path.join(tmp, "case.ron")
    ours_exr = os.path.join(tmp, "ours.exr")
    with open(shot, "w") as f:
        f.write(CATCHER_SHOT.format(hdri=json.dumps(hdri), fov=FOV, w=W, h=H,
                                    height=CAMERA_HEIGHT, pitch=CAMERA_PITCH,
                                    out=json.dumps(ours_exr)))

    def ratio(out):
        shaded, open_ = read_exr(out), read_exr(out.replace(".exr", ".open.exr"))
        return [[s / o if o > 0 else 1.0 for s, o in zip(shaded[c], open_[c])] for c in range(3)]

    truth_exr = os.path.join(tmp, "truth.exr")
    _, truth_own = cycles(a.blender, hdri, truth_exr, a.truth, "catcher")
    truth = ratio(truth_exr)
    samples = [int(x) for x in a.samples.split(",")]
    ours_times, walls, owns = interleaved(a, shot, ours_exr, hdri, tmp, samples, "catcher")
    alpha = read_exr(ours_exr, alpha=True)[3]
    ground = ground_pixels()
    mask = [ground[i] and alpha[i] == 0.0 for i in range(W * H)]
    shadow = read_exr(ours_exr, alpha=True, layer="shadow")[:3]
    n = sum(mask)
    shaded = sum(1 for i in range(W * H) if mask[i] and truth[0][i] < 0.95)

    def errors(img):
        e = sorted(abs(img[c][i] - truth[c][i]) for i in range(W * H) if mask[i] for c in range(3))
        mae = sum(e) / len(e)
        mse = sum(x * x for x in e) / len(e)
        return mae, e[len(e) * 99 // 100], 10.0 * math.log10(1.0 / mse) if mse > 0 else float("inf")

    ours = errors(shadow)
    rows = []
    for s in samples:
        mae, p99, db = errors(ratio(os.path.join(tmp, f"cycles{s}.exr")))
        r = median([o / w for o, w in zip(ours_times, walls[s])])
        rows.append((s, median(walls[s]), median(owns[s]), mae, p99, db, r))
    md = [
        "# Cycles against worldproj: the shadow on a catcher",
        "",
        "Written by `python3 tools/cycles.py --case catcher` (Blender 3.4 installed; not in CI). "
        "The two balls of report/cycles.md (a mirror and a Lambertian 0.8, radius 0.5, 0.3 m "
        f"apart) standing on the ground y = -0.5 in the courtyard HDRI, {W}x{H}, a "
        f"{FOV:.0f}-degree lens {CAMERA_HEIGHT} m up, pitched {CAMERA_PITCH:.0f} degrees. "
        "worldproj's ground is a `Catcher` and its figure is the `shadow` layer; Cycles' ground "
        "is a diffuse 0.8 rendered with the balls and without them (diffuse bounces 0: the "
        "world's light where nothing blocks it), its figure the ratio of the two. The truth is "
        f"that ratio at {a.truth} samples ({truth_own:.1f} s of rendering for the pair). Errors "
        f"of the ratio over the {n} ground pixels no ball covers ({shaded} of them below 0.95 "
        f"in the truth); PSNR with a peak of 1. Times are whole processes, medians of {a.runs} "
        "runs interleaved; a Cycles process renders both images of its pair.",
        "",
        "Where the models differ: worldproj's light is the world's cube at 32 texels a face "
        "(`shading::occlusion::LIGHT_EDGE`), a shadow ray per texel its blockers cross, where "
        "Cycles samples the full HDRI; Cycles' balls are meshes; its pixel filter is "
        "Blackman-Harris 1.5 pixels wide. Cycles' shadow-catcher pass would also count light "
        "the balls reflect onto the ground, which neither figure here holds.",
        "",
        "| renderer | process time | render time | mean abs. error | 99th percentile | PSNR | worldproj's time over this |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        f"| worldproj, `shadow` layer | {median(ours_times):.2f} s | | {ours[0]:.4f} | {ours[1]:.4f} | {ours[2]:.1f} dB | 1 |",
    ]
    for s, wall, own, mae, p99, db, r in rows:
        md.append(f"| Cycles, {s} samples | {wall:.2f} s | {own:.2f} s | {mae:.4f} | {p99:.4f} | {db:.1f} dB | {r:.3f} |")
    text = "\n".join(md) + "\n"
    with open(os.path.join(REPO, "report/cycles_catcher.md"), "w") as f:
        f.write(text)
    print(text)


if __name__ == "__main__":
    main()
