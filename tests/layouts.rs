//! Cube layouts: pack / unpack round trips, the crosses against a hand-written table of which
//! face sits in which cell, the crosses as true unfoldings of the cube, the OpenGL/KTX face
//! convention against the GL major-axis table, and shape detection.

mod common;

use glam::{DVec3, Vec3};
use worldproj::io::layout::{
    detect, pack, read_six, unpack, write_six, CubeLayout, FaceConvention, Shape,
};
use worldproj::math::geom::CubeFace;
use worldproj::world::cubemap::CubeMap;
use worldproj::world::image::Image;

const FULL_LAYOUTS: [CubeLayout; 5] = [
    CubeLayout::Hcross,
    CubeLayout::Vcross,
    CubeLayout::C6x1,
    CubeLayout::C3x2,
    CubeLayout::C1x6,
];

/// A cube whose texels store their own (unit) direction.
fn direction_cube(n: usize, half: bool) -> CubeMap {
    common::fill_cube(n, half, |d| d.as_vec3())
}

fn gl_allowed(layout: CubeLayout) -> bool {
    matches!(
        layout,
        CubeLayout::Six | CubeLayout::C6x1 | CubeLayout::C3x2 | CubeLayout::C1x6
    )
}

#[test]
fn pack_unpack_round_trips() {
    for n in [1, 2, 5, 8] {
        let cube = direction_cube(n, false);
        for layout in FULL_LAYOUTS {
            for conv in [FaceConvention::Natural, FaceConvention::Gl] {
                if !gl_allowed(layout) && conv == FaceConvention::Gl {
                    assert!(pack(&cube, layout, conv).is_err(), "{layout:?} {conv:?}");
                    let img = Image::new(layout.canvas(n).0, layout.canvas(n).1);
                    assert!(unpack(&img, layout, conv).is_err(), "{layout:?} {conv:?}");
                    continue;
                }
                let img = pack(&cube, layout, conv).unwrap();
                assert_eq!((img.width, img.height), layout.canvas(n), "{layout:?}");
                let back = unpack(&img, layout, conv).unwrap();
                assert_eq!(back, cube, "{layout:?} {conv:?} n={n}");
                // The file image is not the same for both conventions (except trivially).
                if conv == FaceConvention::Gl && n > 1 {
                    assert_ne!(img, pack(&cube, layout, FaceConvention::Natural).unwrap());
                }
            }
        }
        // A full cube does not go into a half layout, nor a half-cube into a full one.
        assert!(pack(&cube, CubeLayout::HalfHcross, FaceConvention::Natural).is_err());
    }
    for n in [2, 4, 8] {
        let half = direction_cube(n, true);
        let img = pack(&half, CubeLayout::HalfHcross, FaceConvention::Natural).unwrap();
        assert_eq!((img.width, img.height), (4 * n, 3 * n / 2));
        assert_eq!(
            unpack(&img, CubeLayout::HalfHcross, FaceConvention::Natural).unwrap(),
            half
        );
        assert!(pack(&half, CubeLayout::HalfHcross, FaceConvention::Gl).is_err());
        for layout in FULL_LAYOUTS {
            assert!(
                pack(&half, layout, FaceConvention::Natural).is_err(),
                "{layout:?}"
            );
        }
    }
    // The six-file layout goes through write_six / read_six, not pack.
    assert!(pack(
        &direction_cube(4, false),
        CubeLayout::Six,
        FaceConvention::Natural
    )
    .is_err());
}

#[test]
fn six_files_round_trip() {
    use worldproj::io::image_file::{encode_image, read_image, Display, Format};
    for half in [false, true] {
        for conv in [FaceConvention::Natural, FaceConvention::Gl] {
            let cube = direction_cube(8, half);
            let dir = tempfile::tempdir().unwrap();
            let base = dir.path().join("sky.exr");
            let written = write_six(&cube, &base, conv, |to, dest, img| {
                encode_image(to, dest, Format::Exr, img, &Display::default())
            })
            .unwrap();
            let names: Vec<String> = written
                .iter()
                .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
                .collect();
            let mut want = vec![
                "sky_px.exr",
                "sky_nx.exr",
                "sky_py.exr",
                "sky_ny.exr",
                "sky_pz.exr",
                "sky_nz.exr",
            ];
            if half {
                want.retain(|n| *n != "sky_ny.exr");
            }
            assert_eq!(names, want);
            // Nothing else is left in the folder (no temporary names).
            let mut on_disk: Vec<String> = std::fs::read_dir(dir.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            on_disk.sort();
            let mut want_sorted = want.clone();
            want_sorted.sort();
            assert_eq!(on_disk, want_sorted);
            // In the GL convention the +X file is the natural face mirrored left-right.
            let px = read_image(&dir.path().join("sky_px.exr")).unwrap();
            let natural_px = cube.face(CubeFace::PosX);
            match conv {
                FaceConvention::Natural => assert_eq!(&px, natural_px),
                FaceConvention::Gl => assert_eq!(px, natural_px.flipped_h()),
            }
            let back = read_six(&base, conv, read_image).unwrap();
            assert_eq!(back, cube, "half {half} {conv:?}");
            // Any face's name, or a {face} pattern, names the same six files.
            let again = read_six(&dir.path().join("sky_nz.exr"), conv, read_image).unwrap();
            assert_eq!(again, cube);
            let again = read_six(&dir.path().join("sky_{face}.exr"), conv, read_image).unwrap();
            assert_eq!(again, cube);
        }
    }
}

/// A failure while writing the fourth face leaves no face behind: the set is all or nothing.
#[test]
fn six_files_are_written_all_or_nothing() {
    use std::cell::Cell;
    use worldproj::io::image_file::{encode_image, Display, Format};
    let dir = tempfile::tempdir().unwrap();
    let count = Cell::new(0);
    let res = write_six(
        &direction_cube(8, false),
        &dir.path().join("sky.exr"),
        FaceConvention::Natural,
        |to, dest, img| {
            count.set(count.get() + 1);
            if count.get() == 4 {
                return Err(worldproj::error::Error::invalid("disk full (simulated)"));
            }
            encode_image(to, dest, Format::Exr, img, &Display::default())
        },
    );
    assert!(res.is_err());
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The cell (column, row, in face edges) of each face, and whether it is turned by 180
/// degrees, written from the layout docs: hcross is -X -Z +X +Z across the middle with +Y above
/// and -Y below -Z; vcross is +Y, -Z, -Y, +Z (turned) down the middle with -X and +X beside -Z;
/// ffmpeg's strips are `rludfb` = +X -X +Y -Y -Z +Z; GL strips are +X -X +Y -Y +Z -Z.
fn table(layout: CubeLayout, conv: FaceConvention) -> Vec<(CubeFace, usize, usize, bool)> {
    use CubeFace::*;
    let strip = match conv {
        FaceConvention::Natural => [PosX, NegX, PosY, NegY, NegZ, PosZ],
        FaceConvention::Gl => [PosX, NegX, PosY, NegY, PosZ, NegZ],
    };
    match layout {
        CubeLayout::Hcross => vec![
            (PosY, 1, 0, false),
            (NegX, 0, 1, false),
            (NegZ, 1, 1, false),
            (PosX, 2, 1, false),
            (PosZ, 3, 1, false),
            (NegY, 1, 2, false),
        ],
        CubeLayout::Vcross => vec![
            (PosY, 1, 0, false),
            (NegX, 0, 1, false),
            (NegZ, 1, 1, false),
            (PosX, 2, 1, false),
            (NegY, 1, 2, false),
            (PosZ, 1, 3, true),
        ],
        CubeLayout::C6x1 => vec![
            (strip[0], 0, 0, false),
            (strip[1], 1, 0, false),
            (strip[2], 2, 0, false),
            (strip[3], 3, 0, false),
            (strip[4], 4, 0, false),
            (strip[5], 5, 0, false),
        ],
        CubeLayout::C3x2 => vec![
            (strip[0], 0, 0, false),
            (strip[1], 1, 0, false),
            (strip[2], 2, 0, false),
            (strip[3], 0, 1, false),
            (strip[4], 1, 1, false),
            (strip[5], 2, 1, false),
        ],
        CubeLayout::C1x6 => vec![
            (strip[0], 0, 0, false),
            (strip[1], 0, 1, false),
            (strip[2], 0, 2, false),
            (strip[3], 0, 3, false),
            (strip[4], 0, 4, false),
            (strip[5], 0, 5, false),
        ],
        _ => unreachable!(),
    }
}

/// The face image as the file stores it in `conv`, from the GL table: side faces mirrored
/// left-right, +Y and -Y top-bottom.
fn in_convention(face: CubeFace, img: &Image, conv: FaceConvention) -> Image {
    match (conv, face) {
        (FaceConvention::Natural, _) => img.clone(),
        (FaceConvention::Gl, CubeFace::PosY | CubeFace::NegY) => {
            Image::from_fn(img.width, img.height, |x, y| img.get(x, img.height - 1 - y))
        }
        (FaceConvention::Gl, _) => {
            Image::from_fn(img.width, img.height, |x, y| img.get(img.width - 1 - x, y))
        }
    }
}

#[test]
fn placements_match_the_table() {
    let n = 6;
    let cube = direction_cube(n, false);
    for layout in FULL_LAYOUTS {
        for conv in [FaceConvention::Natural, FaceConvention::Gl] {
            if !gl_allowed(layout) && conv == FaceConvention::Gl {
                continue;
            }
            let img = pack(&cube, layout, conv).unwrap();
            let mut covered = vec![false; img.width * img.height];
            for (face, cx, cy, turned) in table(layout, conv) {
                let want = in_convention(face, cube.face(face), conv);
                for y in 0..n {
                    for x in 0..n {
                        let (sx, sy) = if turned {
                            (n - 1 - x, n - 1 - y)
                        } else {
                            (x, y)
                        };
                        let (px, py) = (cx * n + x, cy * n + y);
                        assert_eq!(
                            img.get(px, py),
                            want.get(sx, sy),
                            "{layout:?} {conv:?}: {face:?} texel ({sx},{sy})"
                        );
                        covered[py * img.width + px] = true;
                    }
                }
            }
            // Cells without a face are black.
            for (i, c) in covered.iter().enumerate() {
                if !c {
                    assert_eq!(img.pixels[i], Vec3::ZERO, "{layout:?}: pixel {i}");
                }
            }
        }
    }
    // The half cross: +Y over the upper halves of -X -Z +X +Z.
    let half = direction_cube(n, true);
    let img = pack(&half, CubeLayout::HalfHcross, FaceConvention::Natural).unwrap();
    use CubeFace::*;
    for (face, cx, cy2) in [
        (PosY, 1, 0),
        (NegX, 0, 2),
        (NegZ, 1, 2),
        (PosX, 2, 2),
        (PosZ, 3, 2),
    ] {
        let f = half.face(face);
        for y in 0..f.height {
            for x in 0..n {
                assert_eq!(
                    img.get(cx * n + x, cy2 * n / 2 + y),
                    f.get(x, y),
                    "{face:?}"
                );
            }
        }
    }
}

/// A cross is an unfolding of the cube: wherever two stored texels touch in the canvas, their
/// directions are neighbours on the sphere (at most about a texel apart).
#[test]
fn crosses_are_unfoldings_of_the_cube() {
    let n = 16;
    let max_step = 2.0 / n as f32 * 1.05; // a texel at the face centre, in angle
    for (layout, half) in [
        (CubeLayout::Hcross, false),
        (CubeLayout::Vcross, false),
        (CubeLayout::HalfHcross, true),
    ] {
        let img = pack(&direction_cube(n, half), layout, FaceConvention::Natural).unwrap();
        let mut pairs = 0;
        for y in 0..img.height {
            for x in 0..img.width {
                let a = img.get(x, y);
                if a == Vec3::ZERO {
                    continue;
                }
                for (bx, by) in [(x + 1, y), (x, y + 1)] {
                    if bx >= img.width || by >= img.height {
                        continue;
                    }
                    let b = img.get(bx, by);
                    if b == Vec3::ZERO {
                        continue;
                    }
                    let ang = a.angle_between(b);
                    assert!(
                        ang < max_step,
                        "{layout:?}: ({x},{y}) {a} vs ({bx},{by}) {b}"
                    );
                    pairs += 1;
                }
            }
        }
        assert!(pairs > 5 * n * n, "{layout:?}: {pairs}");
        // And the picture is upright: the middle of the top cell looks up, the middle of the
        // cell below it looks forward (-Z).
        let up = img.get(n + n / 2, n / 2);
        assert!(up.angle_between(Vec3::Y) < max_step, "{layout:?}: {up}");
        if half {
            // The stored upper half of -Z: forward, above the horizon.
            let fwd = img.get(n + n / 2, n + n / 4);
            assert!(
                fwd.dot(Vec3::NEG_Z) > 0.8 && fwd.y > 0.0,
                "{layout:?}: {fwd}"
            );
        } else {
            let fwd = img.get(n + n / 2, n + n / 2);
            assert!(
                fwd.angle_between(Vec3::NEG_Z) < max_step,
                "{layout:?}: {fwd}"
            );
        }
    }
}

/// The GL major-axis table: for a face and texel (s, t) in [0, 1] (t from the top of the stored
/// image), the direction it stands for.
fn gl_dir(face: usize, s: f64, t: f64) -> DVec3 {
    let (sc, tc) = (2.0 * s - 1.0, 2.0 * t - 1.0);
    // Each face: ma = 1 along its axis, and (sc, tc) from the table solved for the others.
    let d = match face {
        // +X: sc = -rz, tc = -ry
        0 => DVec3::new(1.0, -tc, -sc),
        // -X: sc = +rz, tc = -ry
        1 => DVec3::new(-1.0, -tc, sc),
        // +Y: sc = +rx, tc = +rz
        2 => DVec3::new(sc, 1.0, tc),
        // -Y: sc = +rx, tc = -rz
        3 => DVec3::new(sc, -1.0, -tc),
        // +Z: sc = +rx, tc = -ry
        4 => DVec3::new(sc, -tc, 1.0),
        // -Z: sc = -rx, tc = -ry
        5 => DVec3::new(-sc, -tc, -1.0),
        _ => unreachable!(),
    };
    d.normalize()
}

/// The forward GL lookup, to check gl_dir against the table itself.
fn gl_face_st(d: DVec3) -> (usize, f64, f64) {
    let a = d.abs();
    let (face, sc, tc, ma) = if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            (0, -d.z, -d.y, a.x)
        } else {
            (1, d.z, -d.y, a.x)
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            (2, d.x, d.z, a.y)
        } else {
            (3, d.x, -d.z, a.y)
        }
    } else if d.z > 0.0 {
        (4, d.x, -d.y, a.z)
    } else {
        (5, -d.x, -d.y, a.z)
    };
    (face, (sc / ma + 1.0) / 2.0, (tc / ma + 1.0) / 2.0)
}

#[test]
fn gl_convention_matches_the_major_axis_table() {
    let n = 8;
    let cube = direction_cube(n, false);
    for layout in [CubeLayout::C6x1, CubeLayout::C1x6, CubeLayout::C3x2] {
        let img = pack(&cube, layout, FaceConvention::Gl).unwrap();
        for face in 0..6 {
            let (cx, cy) = match layout {
                CubeLayout::C6x1 => (face, 0),
                CubeLayout::C1x6 => (0, face),
                _ => (face % 3, face / 3),
            };
            for t in 0..n {
                for s in 0..n {
                    let (sf, tf) = ((s as f64 + 0.5) / n as f64, (t as f64 + 0.5) / n as f64);
                    let want = gl_dir(face, sf, tf);
                    // The table's own round trip.
                    let (f2, s2, t2) = gl_face_st(want);
                    assert_eq!(f2, face);
                    assert!((s2 - sf).abs() < 1e-12 && (t2 - tf).abs() < 1e-12);
                    let got = img.get(cx * n + s, cy * n + t).as_dvec3();
                    assert!(
                        (got - want).length() < 1e-6,
                        "{layout:?} GL face {face} texel ({s},{t}): stored {got}, table {want}"
                    );
                }
            }
        }
    }
    // Reading a GL strip written from the table gives the natural cube.
    let gl = Image::from_fn(6 * n, n, |x, y| {
        let (face, s) = (x / n, x % n);
        gl_dir(
            face,
            (s as f64 + 0.5) / n as f64,
            (y as f64 + 0.5) / n as f64,
        )
        .as_vec3()
    });
    let back = unpack(&gl, CubeLayout::C6x1, FaceConvention::Gl).unwrap();
    for face in CubeFace::ALL {
        for y in 0..n {
            for x in 0..n {
                let a = back.face(face).get(x, y);
                let b = cube.face(face).get(x, y);
                assert!((a - b).length() < 1e-6, "{face:?} ({x},{y})");
            }
        }
    }
}

#[test]
fn detect_recognises_each_layout() {
    for n in [1usize, 2, 3, 7, 8, 64, 100, 512] {
        for layout in FULL_LAYOUTS {
            let (w, h) = layout.canvas(n);
            assert_eq!(
                detect(w, h),
                Shape::Cube(layout),
                "{layout:?} n={n} ({w}x{h})"
            );
            assert_eq!(layout.face_size(w, h), Some(n));
        }
        let (w, h) = CubeLayout::HalfHcross.canvas(n);
        if n % 2 == 0 {
            assert_eq!(detect(w, h), Shape::Cube(CubeLayout::HalfHcross), "n={n}");
            assert_eq!(CubeLayout::HalfHcross.face_size(w, h), Some(n));
        } else {
            assert_eq!(CubeLayout::HalfHcross.face_size(w, h), None, "odd n={n}");
        }
    }
    // Hand-picked canvas sizes.
    assert_eq!(detect(6 * 256, 256), Shape::Cube(CubeLayout::C6x1));
    assert_eq!(detect(256, 6 * 256), Shape::Cube(CubeLayout::C1x6));
    assert_eq!(detect(768, 512), Shape::Cube(CubeLayout::C3x2));
    assert_eq!(detect(1024, 768), Shape::Cube(CubeLayout::Hcross));
    assert_eq!(detect(768, 1024), Shape::Cube(CubeLayout::Vcross));
    assert_eq!(detect(1024, 384), Shape::Cube(CubeLayout::HalfHcross));
    assert_eq!(detect(4096, 2048), Shape::Equirect);
    assert_eq!(detect(1000, 1000), Shape::Square);
    assert_eq!(detect(1920, 1080), Shape::Unknown);
    assert_eq!(detect(1025, 768), Shape::Unknown);
    assert_eq!(CubeLayout::Six.face_size(512, 512), None);
    assert_eq!(CubeLayout::Hcross.face_size(0, 0), None);
}
