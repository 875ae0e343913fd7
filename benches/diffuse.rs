//! The diffuse illumination map: each method's `compute`, and `eval` per lookup.
//!
//! `cargo bench --bench diffuse`. Direct and SH9 are timed on a 1024^2-face cube of the
//! shipped sunset HDRI (baked bilinearly, as the sampler bakes its base level; rayon's
//! threads); Brute, which sums every texel for every stored normal, on a 64^2-face cube.
//! Lookups are timed over seeded uniformly random normals, one thread, on maps with and
//! without sources. The error figures that go with these times come from
//! `examples/diffuse_error.rs`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{DMat3, DVec3};
use worldproj::filter::texels::Level;
use worldproj::io::image_file::read_image;
use worldproj::math::geom::FaceSet;
use worldproj::math::Rng;
use worldproj::projection::{Flat, View};
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod, DiffuseOptions};
use worldproj::world::bake::bake;
use worldproj::world::World;

/// The shipped sunset baked into a cube of face edge `n`, padded as the sampler's level.
fn sunset(n: usize) -> Level {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/hdri/sunset.exr");
    let image = read_image(std::path::Path::new(path)).expect("assets/hdri/sunset.exr");
    let world = World::Flat {
        image,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    Level::pad(&bake(&world, n, FaceSet::ALL), FaceSet::ALL)
}

fn compute(c: &mut Criterion) {
    let big = sunset(1024);
    let small = sunset(64);
    let mut g = c.benchmark_group("diffuse_compute");
    g.sample_size(10);
    g.bench_function("direct_1024", |b| {
        b.iter(|| black_box(DiffuseMap::compute(&big, DiffuseMethod::Direct, 32)))
    });
    g.bench_function("sh9_1024", |b| {
        b.iter(|| black_box(DiffuseMap::compute(&big, DiffuseMethod::Sh9, 32)))
    });
    g.bench_function("brute_64", |b| {
        b.iter(|| black_box(DiffuseMap::compute(&small, DiffuseMethod::Brute, 32)))
    });
    g.bench_function("direct_64", |b| {
        b.iter(|| black_box(DiffuseMap::compute(&small, DiffuseMethod::Direct, 32)))
    });
    g.finish();

    let mut rng = Rng(42);
    let dirs: Vec<DVec3> = (0..4096).map(|_| rng.unit_dir()).collect();
    let with = DiffuseMap::compute(&big, DiffuseMethod::Direct, 32);
    let without = DiffuseMap::compute_with(
        &big,
        &DiffuseOptions {
            max_sources: 0,
            ..DiffuseOptions::default()
        },
    );
    let mut g = c.benchmark_group("diffuse_eval");
    g.throughput(Throughput::Elements(dirs.len() as u64));
    for (name, map) in [("sources", &with), ("no_sources", &without)] {
        g.bench_function(name, |b| {
            b.iter(|| {
                for d in &dirs {
                    black_box(map.eval(black_box(*d)));
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, compute);
criterion_main!(benches);
