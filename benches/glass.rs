//! The cost of a glass pixel against a mirror pixel, shading alone (no primary ray): a grid
//! of camera rays over a sphere of radius 1 at 4 m, each hit shaded as a mirror, as traced
//! glass and as bent glass from the same world, side by side. `cargo bench --bench glass`.

use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{DVec3, Vec3};
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::scene::{Instance, Placement, Shape, SurfaceHit};
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, GlassMode, Material, Paths, RayCone, Sight};
use worldproj::world::World;

fn bench(c: &mut Criterion) {
    let world = World::Function(Arc::new(|d: DVec3| {
        Vec3::new(
            (1.0 + (7.0 * d.x).sin() * 0.5) as f32,
            (1.0 + (5.0 * d.y).cos() * 0.5) as f32,
            (1.0 + d.z * 0.3) as f32,
        )
    }));
    let build = BuildOptions {
        bake_size: Some(512),
        ..BuildOptions::default()
    };
    let sampler =
        Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build).unwrap();
    let diffuse = DiffuseMap::compute(
        sampler.pyramid().unwrap().base(),
        DiffuseMethod::default(),
        32,
    );
    let env = Environment::new(&sampler, &diffuse);
    let inst = Instance::new(
        Shape::Sphere { radius: 1.0 },
        0,
        &Placement {
            position: DVec3::new(0.0, 0.0, -4.0),
            ..Placement::IDENTITY
        },
    );
    // 200 x 200 rays over the sphere, a pixel's spread of 1/800 radian.
    let step = 1.0 / 800.0;
    let hits: Vec<(SurfaceHit, RayCone)> = (0..200 * 200)
        .filter_map(|i| {
            let (x, y) = ((i % 200) as f64 - 100.0, (i / 200) as f64 - 100.0);
            let d = DVec3::new(x * 0.0026, y * 0.0026, -1.0).normalize();
            let ray = RayCone::pinhole(d, DVec3::X * step, DVec3::Y * step);
            inst.intersect(DVec3::ZERO, d, f64::INFINITY)
                .map(|h| (h, ray))
        })
        .collect();
    let mut g = c.benchmark_group("glass_vs_mirror_shading");
    g.throughput(Throughput::Elements(hits.len() as u64));
    let materials = [
        (
            "mirror",
            Material::Env {
                diffuse: Vec3::ZERO,
                specular: Vec3::ONE,
                roughness: 0.0,
                ior: None,
            },
        ),
        (
            "glass_traced",
            Material::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                mode: GlassMode::Traced,
            },
        ),
        (
            "glass_bent",
            Material::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                mode: GlassMode::Bent,
            },
        ),
    ];
    for (name, m) in &materials {
        g.bench_function(*name, |b| {
            b.iter(|| {
                hits.iter()
                    .map(|(h, r)| m.shade(&env, Sight::Instant((h, r, &inst)), &Paths::WORLD))
                    .sum::<Vec3>()
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
