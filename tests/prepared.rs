//! Prepared worlds: the tiled, mip-mapped files hold exactly the pyramid, are read back in
//! part (faces and levels), and a shot rendered from a part equals one rendered from all.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use worldproj::io::image_file::read_image;
use worldproj::io::prepared::{read_prepared, write_prepared};
use worldproj::math::geom::{CubeFace, FaceSet};
use worldproj::world::mip::MipCube;

fn world(d: DVec3) -> Vec3 {
    Vec3::new(
        (1.0 + (9.0 * d.x).sin() * d.y) as f32,
        (d.z * d.z) as f32,
        (3.0 * d.y).cos().abs() as f32,
    )
}

fn stats_all(base: &std::path::Path) -> worldproj::io::prepared::ReadStats {
    read_prepared(base, FaceSet::ALL, 0).unwrap().1
}

fn all_chunks(s: &worldproj::io::prepared::ReadStats) -> usize {
    s.chunks_read + s.chunks_skipped
}

#[test]
fn prepared_files_hold_the_pyramid_and_read_back_in_part() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("w.exr");
    for (n, half) in [(200usize, false), (96, true)] {
        let mip = MipCube::build(fill_cube(n, half, world));
        let written = write_prepared(&mip, &base).unwrap();
        assert_eq!(written.len(), if half { 5 } else { 6 });
        // Everything: bit for bit the pyramid.
        let (all, stats) = read_prepared(&base, FaceSet::ALL, 0).unwrap();
        assert_eq!(stats.chunks_skipped, 0);
        assert_eq!(all.levels.len(), mip.levels.len());
        for (a, b) in all.levels.iter().zip(&mip.levels) {
            assert_eq!(a, b, "n={n} half={half}");
        }
        // Two faces from level 2 down: those levels, those faces, the rest black, and fewer
        // chunks decompressed.
        let faces: FaceSet = [CubeFace::NegZ, CubeFace::PosX].into_iter().collect();
        let (part, stats) = read_prepared(&base, faces, 2).unwrap();
        let (_, two_faces_all_levels) = read_prepared(&base, faces, 0).unwrap();
        assert_eq!(part.levels.len(), mip.levels.len() - 2);
        assert!(stats.chunks_skipped > 0, "{stats:?}");
        assert!(
            stats.chunks_read < two_faces_all_levels.chunks_read,
            "{stats:?} vs {two_faces_all_levels:?}"
        );
        assert!(
            two_faces_all_levels.chunks_read < all_chunks(&stats_all(&base)),
            "faces were skipped"
        );
        for (k, level) in part.levels.iter().enumerate() {
            for f in CubeFace::ALL {
                let got = level.face(f);
                let want = mip.levels[k + 2].face(f);
                if faces.contains(f) {
                    assert_eq!(got, want, "level {} {f:?}", k + 2);
                } else {
                    assert!(
                        got.pixels.iter().all(|p| *p == Vec3::ZERO),
                        "{f:?} not read"
                    );
                }
            }
        }
        for (_, p) in worldproj::io::layout::six_paths(&base) {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A minified shot reads only some faces and levels of a prepared world, and its frames are
/// identical to those rendered from the whole pyramid.
#[test]
fn shot_from_a_prepared_world_reads_a_part_and_renders_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let prep = dir.path().join("court.exr");
    worldproj_ok(&["prepare", &s(&courtyard()), &s(&prep), "--size", "512"]);
    let shot = dir.path().join("shot.ron");
    std::fs::write(
        &shot,
        format!(
            r#"Shot(
    name: "p",
    world: File(path: "{}"),
    camera: (lens: Perspective(fov: 30), keys: [(frame: 1, yaw: 5), (frame: 2, yaw: 15, pitch: 5)]),
    resolution: (32, 18),
    frames: (1, 2),
    output: "{}/{{frame}}.exr",
    filter: ewa,
)"#,
            dir.path().join("court_px.exr").display(),
            dir.path().join("unused").display()
        ),
    )
    .unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let planned = worldproj_ok(&["render", &s(&shot), "--out", &s(&a)]);
    let whole = worldproj_ok(&["render", &s(&shot), "--out", &s(&b), "--no-plan"]);
    for f in 1..=2 {
        let x = read_image(&a.join(format!("{f}.exr"))).unwrap();
        let y = read_image(&b.join(format!("{f}.exr"))).unwrap();
        assert_eq!(x, y, "frame {f}");
    }
    let mib = |o: &std::process::Output| -> f64 {
        let t = String::from_utf8_lossy(&o.stderr).to_string();
        let i = t.find("world ").expect("summary gives the world's memory") + 6;
        t[i..].split_whitespace().next().unwrap().parse().unwrap()
    };
    let (m_planned, m_whole) = (mib(&planned), mib(&whole));
    eprintln!("world memory: planned {m_planned} MiB, whole {m_whole} MiB");
    assert!(
        m_planned < m_whole / 4.0,
        "planned {m_planned} MiB vs whole {m_whole} MiB"
    );
    // Of the faces it reads, the narrow view decompresses a small part.
    let t = String::from_utf8_lossy(&planned.stderr).to_string();
    let i = t
        .find("prepared world: ")
        .expect("summary gives the tiles read")
        + 16;
    let nums: Vec<usize> = t[i..]
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .take(2)
        .collect();
    eprintln!("tiles read {} of {}", nums[0], nums[1]);
    assert!(nums[0] * 3 < nums[1] * 2, "{t}");
}
