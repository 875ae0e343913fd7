//! The report command runs end to end (quick mode) and writes tables with every view, motion
//! and method, and three PNG plots; its figures are checked against what is known without
//! it: EWA beats point sampling in every view, the summary's ratios are the tables', the EXR
//! sizes differ by what the format says half floats save, half floats change values by at
//! most 2^-11, the BVH's triangle count is the model file's, and the accuracy goals it states
//! hold.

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
        let img = ::image::open(out.join(png)).unwrap().to_rgb8();
        assert_eq!((img.width(), img.height()), (w, h), "{png}");
        // A plot, not a blank canvas: its lines and labels are in several colours.
        let colours: std::collections::BTreeSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(colours.len() > 8, "{png}: {} colours", colours.len());
    }
    filter_figures(&std::fs::read_to_string(out.join("filters.md")).unwrap());
    file_figures(&std::fs::read_to_string(out.join("files.md")).unwrap());
    object_figures(&std::fs::read_to_string(out.join("objects.md")).unwrap());
}

/// The cells of a markdown table row.
fn cells(line: &str) -> Vec<&str> {
    line.trim()
        .trim_matches('|')
        .split('|')
        .map(str::trim)
        .collect()
}

/// The number a cell or phrase starts with (`42.2 dB`, `0.013%`, `2.46x`).
fn number(text: &str) -> f64 {
    let end = text
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(text.len());
    text[..end]
        .parse()
        .unwrap_or_else(|_| panic!("no number at {text:?}"))
}

/// The number written after `before` in `text`.
fn after(text: &str, before: &str) -> f64 {
    let at = text
        .find(before)
        .unwrap_or_else(|| panic!("no {before:?} in {text}"));
    number(&text[at + before.len()..])
}

/// The ratio `a / b` of two figures the report rounds to `places` decimals, against the one
/// it prints rounded to `shown` decimals: equal within both roundings.
fn assert_ratio(printed: f64, (a, b): (f64, f64), (places, shown): (i32, i32), what: &str) {
    let half = |p: i32| 0.5 * 10f64.powi(-p);
    let ratio = a / b;
    let slack = ratio * (half(places) / a + half(places) / b) + half(shown) + 1e-9;
    assert!(
        (printed - ratio).abs() <= slack,
        "{what}: printed {printed}, the table's {a} / {b} = {ratio:.4}"
    );
}

/// filters.md: in every view EWA's error is below nearest's and bilinear's (it integrates
/// the pixel's footprint, they sample a point), and the goals' ratios are the table's.
fn filter_figures(md: &str) {
    let mut rel = std::collections::BTreeMap::new();
    for line in md.lines().filter(|l| l.starts_with("| ")) {
        let c = cells(line);
        if c.len() == 6 && c[3].parse::<f64>().is_ok() {
            rel.insert((c[0].to_string(), c[1].to_string()), number(c[3]));
        }
    }
    // The views: the rows of the first table, which has every method for each.
    let views: std::collections::BTreeSet<String> = rel
        .keys()
        .filter(|k| k.1 == "nearest")
        .map(|k| k.0.clone())
        .collect();
    assert!(views.len() >= 9, "{views:?}");
    for view in &views {
        let e = |m: &str| rel[&(view.clone(), m.to_string())];
        assert!(
            e("ewa") < e("bilinear") && e("ewa") < e("nearest"),
            "{view}: EWA {} against bilinear {} and nearest {}",
            e("ewa"),
            e("bilinear"),
            e("nearest")
        );
        let Some(goal) = md.lines().find(|l| l.starts_with(&format!("- {view}"))) else {
            continue;
        };
        let ratio = |before: &str, a: &str, b: &str| {
            assert_ratio(after(goal, before), (e(a), e(b)), (4, 2), goal);
        };
        ratio("EWA error is ", "bilinear", "ewa");
        ratio("lower than bilinear and ", "trilinear", "ewa");
        ratio("error ratio ", "ewa", "supersample 64");
    }
    let seams = md.lines().find(|l| l.starts_with("- Seams")).unwrap();
    let (across, other) = (
        after(seams, "edge or corner "),
        after(seams, "of the other pixels "),
    );
    let ratio = after(seams, "ratio ");
    assert_ratio(ratio, (across, other), (4, 2), seams);
    assert!(ratio <= 1.2, "{seams}");
}

/// files.md: a half float is two bytes smaller than a float, so the uncompressed frames'
/// sizes differ by two bytes a sample; lossless compressions of floats change nothing, and
/// of halves by at most 2^-11 of a value (11 significant bits); "smaller by" is the ratio of
/// the sizes.
fn file_figures(md: &str) {
    let intro = md
        .lines()
        .find(|l| l.starts_with("Every encoding"))
        .unwrap();
    let size = &intro[intro.find('(').unwrap() + 1..intro.find(')').unwrap()];
    let (w, h) = size.split_once('x').unwrap();
    let (w, h): (u64, u64) = (w.parse().unwrap(), h.parse().unwrap());
    let mut bytes = std::collections::BTreeMap::new();
    let mut rows = 0;
    for line in md.lines().filter(|l| l.starts_with("| ")) {
        let c = cells(line);
        match c.len() {
            5 if c[1] == "f32" || c[1] == "half" => {
                rows += 1;
                bytes.insert((c[0].to_string(), c[1].to_string()), number(c[2]) as u64);
                let change = number(c[4]);
                if c[0] != "dwaa" {
                    let most = if c[1] == "f32" { 0.0 } else { 0.00049 };
                    assert!(change <= most, "{line}");
                }
            }
            4 if c[1].parse::<u64>().is_ok() => {
                assert_ratio(number(c[3]), (number(c[1]), number(c[2])), (0, 1), line);
            }
            _ => {}
        }
    }
    assert_eq!(rows, 10, "{md}");
    let none = |t: &str| bytes[&("none".to_string(), t.to_string())];
    assert_eq!(none("f32") - none("half"), w * h * 3 * 2, "{md}");
}

/// objects.md: the BVH's triangle count is Suzanne's in its file, and the accuracy goals the
/// report states for the spheres hold.
fn object_figures(md: &str) {
    let bvh = md
        .lines()
        .find(|l| l.starts_with("BVH on Suzanne"))
        .unwrap();
    let (triangles, _, _) = model_by_hand(&repo().join("assets/models/suzanne.glb"));
    assert_eq!(after(bvh, "(") as usize, triangles, "{bvh}");
    let row = |start: &str| {
        let line = md
            .lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no row {start}"));
        cells(line)
            .into_iter()
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let mirror = row("| mirror sphere,");
    assert!(number(&mirror[2]) >= 40.0, "{mirror:?}");
    let silhouette = row("| silhouette");
    assert!(number(&silhouette[2]) <= 0.02, "{silhouette:?}");
    let lambert = row("| Lambertian sphere");
    assert!(number(&lambert[2]) <= 1.0, "{lambert:?}");
    let glass = row("| glass, traced");
    assert!(number(&glass[1]) >= 40.0, "{glass:?}");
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
