//! Lookup kernels and whole conversions, on seeded inputs at awkward sizes.
//!
//! `cargo bench --bench lookup`. The figures are throughputs of single-threaded kernels
//! (lookups per second), of the parallel conversion loop and of still frames.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{DMat3, DVec3, Vec3};
use worldproj::filter::Filter;
use worldproj::filter::{render_cube, render_flat};
use worldproj::math::Rng;
use worldproj::projection::{cube::face_uv_from_dir, Flat, View};
use worldproj::world::cubemap::{BelowHorizon, CubeMap};
use worldproj::world::image::Image;
use worldproj::world::{Interp, World};

/// A uniformly random unit direction from the seeded generator, so runs are comparable.
fn random_dir(rng: &mut Rng) -> DVec3 {
    let z = 2.0 * rng.next_f64() - 1.0;
    let a = std::f64::consts::TAU * rng.next_f64();
    let r = (1.0 - z * z).sqrt();
    DVec3::new(r * a.cos(), z, r * a.sin())
}

fn noise_image(w: usize, h: usize, seed: u64) -> Image {
    let mut rng = Rng(seed);
    Image::from_fn(w, h, |_, _| {
        Vec3::new(
            rng.next_f64() as f32,
            rng.next_f64() as f32,
            rng.next_f64() as f32 * 4.0,
        )
    })
}

fn kernels(c: &mut Criterion) {
    let n = 509; // odd, not a power of two
    let mut cube = CubeMap::new(n, false);
    for (i, f) in cube.faces.iter_mut().enumerate() {
        *f = noise_image(n, n, 7 + i as u64);
    }
    let cube_world = World::Cube {
        cube,
        below: BelowHorizon::Error,
    };
    let eq_world = World::Flat {
        image: noise_image(1919, 959, 3),
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let mut rng = Rng(42);
    let dirs: Vec<DVec3> = (0..4096).map(|_| random_dir(&mut rng)).collect();

    let mut g = c.benchmark_group("lookup");
    g.throughput(Throughput::Elements(dirs.len() as u64));
    g.bench_function("face_uv_from_dir", |b| {
        b.iter(|| {
            for d in &dirs {
                black_box(face_uv_from_dir(*d));
            }
        })
    });
    for (name, world) in [("cube509", &cube_world), ("equirect1919x959", &eq_world)] {
        for interp in [Interp::Nearest, Interp::Bilinear] {
            g.bench_function(format!("{name}/{interp:?}"), |b| {
                b.iter(|| {
                    for d in &dirs {
                        black_box(world.sample(*d, interp));
                    }
                })
            });
        }
    }
    g.finish();
}

fn conversions(c: &mut Criterion) {
    let eq = World::Flat {
        image: noise_image(1024, 512, 11),
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let cube = match render_cube(&eq, 256, false, DMat3::IDENTITY, Filter::Bilinear) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    let cube_world = World::Cube {
        cube,
        below: BelowHorizon::Error,
    };
    let mut g = c.benchmark_group("convert");
    g.sample_size(10);
    g.throughput(Throughput::Elements(6 * 256 * 256));
    g.bench_function("equirect1024_to_cube256", |b| {
        b.iter(|| render_cube(&eq, 256, false, DMat3::IDENTITY, Filter::Bilinear))
    });
    g.throughput(Throughput::Elements(1024 * 512));
    g.bench_function("cube256_to_equirect1024", |b| {
        b.iter(|| {
            render_flat(
                &cube_world,
                &View::new(Flat::Equirect, DMat3::IDENTITY),
                1024,
                512,
                Filter::Bilinear,
            )
        })
    });
    g.finish();
}

/// A cube of face edge `n` whose faces are seeded noise (seeds `seed..seed + 6`).
fn noise_cube(n: usize, seed: u64) -> World {
    let mut cube = CubeMap::new(n, false);
    for (i, f) in cube.faces.iter_mut().enumerate() {
        *f = noise_image(n, n, seed + i as u64);
    }
    World::Cube {
        cube,
        below: BelowHorizon::Error,
    }
}

/// Filtered lookups with footprints from magnified (a tenth of a texel) to strongly minified
/// (tens of texels) and anisotropic, on a 509^2 cube.
fn filtered(c: &mut Criterion) {
    use worldproj::filter::{FilterOptions, Footprint, Sampler};
    let n = 509;
    let world = noise_cube(n, 100);
    let mut rng = Rng(5);
    let texel = std::f64::consts::FRAC_PI_2 / n as f64;
    let mut g = c.benchmark_group("filtered");
    for filter in [Filter::Bilinear, Filter::Trilinear, Filter::Ewa] {
        let sampler = match Sampler::new(world.clone(), filter, FilterOptions::default()) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        for (label, size, aniso) in [
            ("0.1 texel", 0.1, 1.0),
            ("4 texels", 4.0, 1.0),
            ("30 texels", 30.0, 1.0),
            ("4x40 texels", 4.0, 10.0),
        ] {
            let fps: Vec<Footprint> = (0..2048)
                .map(|_| {
                    let dir = random_dir(&mut rng);
                    let (a, b) = dir.any_orthonormal_pair();
                    Footprint {
                        dir,
                        dx: a * (size * aniso * texel),
                        dy: b * (size * texel),
                    }
                })
                .collect();
            g.throughput(Throughput::Elements(fps.len() as u64));
            g.bench_function(format!("{filter:?}/{label}"), |bch| {
                bch.iter(|| {
                    for fp in &fps {
                        black_box(sampler.sample(fp));
                    }
                })
            });
        }
    }
    g.finish();
}

/// Swept (motion-blurred) lookups on the same cube: a pixel of about one texel moving 4, 16
/// and 64 texels in a straight line, and 16 texels along an arc; and, for comparison, the
/// still EWA lookup of the same footprint.
fn swept(c: &mut Criterion) {
    use worldproj::filter::{FilterOptions, Footprint, Sampler};
    let n = 509;
    let world = noise_cube(n, 200);
    let sampler = match Sampler::new(world, Filter::Ewa, FilterOptions::default()) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let mut rng = Rng(6);
    let texel = std::f64::consts::FRAC_PI_2 / n as f64;
    let mut g = c.benchmark_group("swept");
    for (label, moved, bow) in [
        ("still", 0.0, 0.0),
        ("4 texels", 4.0, 0.0),
        ("16 texels", 16.0, 0.0),
        ("64 texels", 64.0, 0.0),
        ("16 texels, arc", 16.0, 2.0),
    ] {
        // Pixels within 30 degrees of a face's axis, moving in a random direction.
        let paths: Vec<(Footprint, DVec3, DVec3)> = (0..2048)
            .map(|_| {
                let dir = loop {
                    let d = random_dir(&mut rng);
                    if d.abs().max_element() > 0.87 {
                        break d;
                    }
                };
                let (a, b) = dir.any_orthonormal_pair();
                let t = rng.next_f64() * std::f64::consts::TAU;
                let (m, across) = (a * t.cos() + b * t.sin(), b * t.cos() - a * t.sin());
                let half = m * (0.5 * moved * texel);
                let from = (dir - half + across * (bow * texel)).normalize();
                let to = (dir + half + across * (bow * texel)).normalize();
                let fp = Footprint {
                    dir,
                    dx: a * texel,
                    dy: b * texel,
                };
                (fp, from, to)
            })
            .collect();
        g.throughput(Throughput::Elements(paths.len() as u64));
        g.bench_function(label, |bch| {
            bch.iter(|| {
                for (fp, from, to) in &paths {
                    black_box(if moved == 0.0 {
                        sampler.sample(fp)
                    } else {
                        sampler.sample_swept(fp, *from, *to)
                    });
                }
            })
        });
    }
    g.finish();
}

/// The minified conversion of step 4's goal: a 1024x512 lat-long image into a cube of 64^2
/// faces, bilinear against EWA, each whole as `convert` runs it in memory (the sampler's bake
/// and pyramid, planned for the cube's footprints, then the render); no file I/O.
fn minified_conversion(c: &mut Criterion) {
    use worldproj::filter::{pyramid_edge, render_cube_with, BuildOptions, FilterOptions, Sampler};
    use worldproj::pipeline::plan::{cube_footprints, finest_level_of};
    let eq = World::Flat {
        image: noise_image(1024, 512, 13),
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let mut g = c.benchmark_group("convert_minified");
    g.sample_size(20);
    g.throughput(Throughput::Elements(6 * 64 * 64));
    for filter in [Filter::Bilinear, Filter::Ewa] {
        g.bench_function(format!("equirect1024_to_cube64/{filter:?}"), |b| {
            b.iter(|| {
                let o = FilterOptions::default();
                let first_level = match pyramid_edge(&eq, None) {
                    Some(n) if filter.needs_pyramid() => {
                        finest_level_of(cube_footprints(64, false, DMat3::IDENTITY), n, filter, &o)
                    }
                    _ => 0,
                };
                let build = BuildOptions {
                    first_level,
                    ..BuildOptions::default()
                };
                let s = match Sampler::with_build(eq.clone(), filter, o, &build) {
                    Ok(s) => s,
                    Err(e) => panic!("{e}"),
                };
                black_box(render_cube_with(&s, 64, false, DMat3::IDENTITY))
            })
        });
    }
    g.finish();
}

/// Still frames as a shot renders them: a 60-degree 320x180 view of a 1024^2 noise cube,
/// looking ahead and into a cube corner, its sampler (planned faces and levels) and the
/// lens's Jacobians made once, then one frame per iteration, for bilinear, trilinear and EWA.
fn frames(c: &mut Criterion) {
    use glam::DVec2;
    use worldproj::filter::{
        pyramid_edge, render_flat_cached, BuildOptions, FilterOptions, LensFootprints, Sampler,
    };
    use worldproj::math::geom::{mat, world_from_camera_ypr};
    use worldproj::pipeline::plan::{faces_read, finest_level, Probe};
    use worldproj::projection::Lens;
    let world = noise_cube(1024, 300);
    let (w, h) = (320, 180);
    let lens = Flat::Lens(Lens::perspective(
        60f64.to_radians(),
        16.0 / 9.0,
        DVec2::ZERO,
    ));
    let corner_pitch = (1.0f64 / 3.0f64.sqrt()).asin();
    let mut g = c.benchmark_group("frames");
    g.sample_size(30);
    g.throughput(Throughput::Elements((w * h) as u64));
    for (label, yaw, pitch) in [
        ("forward", 10f64.to_radians(), 5f64.to_radians()),
        ("corner", 135f64.to_radians(), corner_pitch),
    ] {
        let view = View::new(lens, mat(world_from_camera_ypr(yaw, pitch, 0.0)));
        let Some(table) = LensFootprints::new(lens, w, h) else {
            panic!("a small frame's table fits");
        };
        for filter in [Filter::Bilinear, Filter::Trilinear, Filter::Ewa] {
            let o = FilterOptions::default();
            let probe = Probe {
                views: std::slice::from_ref(&view),
                width: w,
                height: h,
                stride: 1,
            };
            let first_level = match pyramid_edge(&world, None) {
                Some(n) if filter.needs_pyramid() => finest_level(probe, n, filter, &o),
                _ => 0,
            };
            let build = BuildOptions {
                faces: faces_read(&[view], w, h),
                bake_size: None,
                first_level,
            };
            let s = match Sampler::with_build(world.clone(), filter, o, &build) {
                Ok(s) => s,
                Err(e) => panic!("{e}"),
            };
            g.bench_function(format!("{label}/{filter:?}"), |b| {
                b.iter(|| black_box(render_flat_cached(&s, &table, view.world_from_view)))
            });
        }
    }
    g.finish();
}

criterion_group!(
    benches,
    kernels,
    conversions,
    filtered,
    swept,
    minified_conversion,
    frames
);
criterion_main!(benches);
