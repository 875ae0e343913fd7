//! The report command runs end to end (quick mode) and writes tables with every view, motion
//! and method, and three PNG plots.

mod common;

use common::*;

#[test]
fn quick_report_writes_table_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let hdri = courtyard();
    worldproj_ok(&[
        "report",
        "--quick",
        "--out",
        out.to_str().unwrap(),
        "--hdri",
        hdri.to_str().unwrap(),
    ]);
    let md = std::fs::read_to_string(out.join("filters.md")).unwrap();
    for case in [
        "forward",
        "cube corner",
        "grazing, near the pole",
        "lat-long output, poles",
        "minified 4096^2",
        "fisheye 180",
        "Omnimax frame",
        "real HDRI 1:1, lat-long world",
        "real HDRI, minified",
    ] {
        for method in [
            "nearest",
            "bilinear",
            "trilinear",
            "ewa",
            "supersample 4",
            "supersample 16",
            "supersample 64",
        ] {
            assert!(
                md.lines()
                    .any(|l| l.starts_with(&format!("| {case}"))
                        && l.contains(&format!("| {method} |"))),
                "no row for {case} / {method}"
            );
        }
    }
    assert!(md.contains("Seams (cube corner view, EWA)"));
    // Step 4's figures: the bake-size table (the default among its rows), the whole minified
    // conversion, and the goals' verdicts.
    assert!(md.contains("## Bake size of a lat-long world"));
    assert!(md
        .lines()
        .any(|l| l.starts_with("| 512 (W/2), the default |")));
    assert!(md.contains("## Minified conversion, whole"));
    assert!(md.contains("EWA's time per frame against bilinear's"));
    assert!(md.contains("with the default bake (goal: at least 48 dB"));
    let md = std::fs::read_to_string(out.join("motion.md")).unwrap();
    for motion in [
        "fast pan",
        "tilt through the zenith",
        "roll",
        "whip pan",
        "Omnimax frame, turning",
    ] {
        for method in ["swept ewa", "32 sub-frames, ewa", "64 sub-frames, bilinear"] {
            assert!(
                md.lines().any(|l| l.starts_with(&format!("| {motion}"))
                    && l.contains(&format!("| {method} |"))),
                "no motion row for {motion} / {method}"
            );
        }
    }
    assert!(md.contains("Motion goals, as measured"));
    // Step 6's figures: the diffuse map's methods per world, the spheres, moving objects
    // against brute force and the frame cost.
    let md = std::fs::read_to_string(out.join("objects.md")).unwrap();
    for world in ["courtyard.exr", "sunset.exr", "procedural sky with sun"] {
        for method in ["brute force", "SH9", "direct (default)"] {
            assert!(
                md.lines()
                    .any(|l| l.starts_with(&format!("| {world} | {method}"))),
                "no diffuse row for {world} / {method}"
            );
        }
    }
    for row in [
        "| mirror sphere",
        "| silhouette",
        "| Lambertian sphere",
        "| rough sphere, roughness 0.4",
        "| the shot's materials",
        "| the renderer",
    ] {
        assert!(md.lines().any(|l| l.starts_with(row)), "no row {row}");
    }
    assert!(md.contains("M primary rays/s"));
    // Step 7's: glass against the sphere's optics, the cost of glass, chrome.
    for row in [
        "| glass, traced",
        "| glass, bent",
        "| glass sphere, traced",
        "| chrome, filtered",
    ] {
        assert!(md.lines().any(|l| l.starts_with(row)), "no row {row}");
    }
    // Step 8's: worlds rendered from models.
    let md = std::fs::read_to_string(out.join("worlds.md")).unwrap();
    for row in [
        "| 64 |",
        "| 256 |",
        "| 128 |",
        "| 256, baked 20 cm off the centre",
    ] {
        assert!(
            md.lines().any(|l| l.starts_with(row)),
            "no row {row} in worlds.md"
        );
    }
    assert!(md.contains("The cost of a bake"));
    for (png, w, h) in [
        ("filters.png", 1600, 800),
        ("resolution.png", 800, 450),
        ("motion.png", 1500, 900),
    ] {
        let img = ::image::open(out.join(png)).unwrap();
        assert_eq!((img.width(), img.height()), (w, h), "{png}");
    }
}

/// `report --only keys --shot` on a small changing scene writes a row per N and
/// interpolation, the goal line and the plot; a shot whose world never changes is refused.
#[test]
fn keys_report_for_a_shot_whose_world_changes() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("keys.ron");
    let text = r#"Shot(
    name: "keys",
    world: Scene(
        objects: [
            (name: "ground", shape: Plane(size: (20.0, 20.0)),
             material: Env(diffuse: (0.5, 0.45, 0.4)),
             keys: [(frame: 1, position: (0.0, -1.0, 0.0))]),
            (name: "ball", shape: Sphere(radius: 0.6), material: Env(diffuse: (0.8, 0.1, 0.1)),
             keys: [(frame: 1, position: (-2.0, 0.0, -3.0)), (frame: 20, position: (2.0, 0.0, -3.0))]),
        ],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 16,
        every: 10,
    ),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1, position: (0.0, 0.0, 2.0))]),
    resolution: (32, 18),
    frames: (1, 20),
    output: "out/f_{frame:04}.exr",
    objects: [(name: "probe", shape: Sphere(radius: 0.5), material: Env(diffuse: (1.0, 1.0, 1.0)),
               keys: [(frame: 1, position: (0.0, 0.0, 0.0))])],
)"#;
    std::fs::write(&shot, text).unwrap();
    let out = dir.path().join("report");
    let (s, o) = (shot.to_str().unwrap(), out.to_str().unwrap());
    let keys_report = || common::worldproj(&["report", "--only", "keys", "--shot", s, "--out", o]);
    let done = keys_report();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
    let md = std::fs::read_to_string(out.join("keys.md")).unwrap();
    for n in [1, 2, 5, 10, 20] {
        for interp in ["linear", "cubic"] {
            let row = format!("| {n} | {interp} |");
            assert!(
                md.lines().any(|l| l.starts_with(&row)),
                "no row {row}:\n{md}"
            );
        }
    }
    // N = 1 makes a world per frame and has no error; N = 20 makes the two ends.
    assert!(md.contains("| 1 | linear | 20 | 0.000% |"), "{md}");
    assert!(md.contains("| 20 | linear | 2 |"), "{md}");
    assert!(md.contains("Goal (N = 10, linear)"));
    let img = ::image::open(out.join("keys.png")).unwrap();
    assert_eq!((img.width(), img.height()), (900, 600));
    assert!(
        !out.join("keys-scratch").exists(),
        "the scratch frames are removed"
    );
    // A world that never changes has nothing to interpolate.
    std::fs::write(
        &shot,
        text.replace("(frame: 20, position: (2.0, 0.0, -3.0))", ""),
    )
    .unwrap();
    let o = common::worldproj(&[
        "report",
        "--only",
        "keys",
        "--shot",
        shot.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("does not change"),
        "{err}"
    );
}
