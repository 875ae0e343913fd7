//! The cost of the ground's shadow at a point: the irradiance a ball and Suzanne hide, by
//! `shading::occlusion::WorldLight` (shadow rays only where the objects' bounding cones are)
//! against the brute force over every texel (`validation::shadows`), side by side, on the
//! courtyard HDRI as cubes of 32 and 64 texels a face edge. `cargo bench --bench occlusion`.

use std::path::Path;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::{DQuat, DVec3};
use worldproj::io::model::load_model;
use worldproj::io::spec::{load_world, WorldSource};
use worldproj::math::geom::FaceSet;
use worldproj::scene::{Instance, MeshShape, Placement, Shape};
use worldproj::shading::occlusion::WorldLight;
use worldproj::validation::shadows::unhidden_irradiance;
use worldproj::world::bake::bake;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let hdri = root.join("assets/hdri/courtyard.exr");
    let world = load_world(&WorldSource::new(hdri), &|_, _| Ok(())).unwrap();
    let suzanne = load_model(&root.join("assets/models/suzanne.glb")).unwrap();
    let objects = [
        Instance::new(
            Shape::Sphere { radius: 0.5 },
            0,
            &Placement {
                position: DVec3::new(0.0, 0.5, 0.0),
                ..Placement::IDENTITY
            },
        ),
        Instance::new(
            Shape::Mesh(Arc::new(MeshShape::new(suzanne))),
            1,
            &Placement {
                position: DVec3::new(1.3, 0.9, 0.4),
                rotation: DQuat::from_rotation_y(-0.6),
                scale: DVec3::splat(0.6),
            },
        ),
    ];
    // Ground points around the objects, in shadow, in penumbra and in the open.
    let points: Vec<DVec3> = (0..8)
        .flat_map(|i| {
            (0..8).map(move |j| DVec3::new(-2.0 + 0.5 * i as f64, 0.0, -2.0 + 0.5 * j as f64))
        })
        .collect();
    let mut group = c.benchmark_group("ground shadow");
    group.throughput(Throughput::Elements(points.len() as u64));
    group.sample_size(10);
    for n in [32, 64] {
        let cube = bake(&world, n, FaceSet::ALL);
        let light = WorldLight::new(&cube);
        group.bench_function(format!("tree, face {n}"), |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|&p| light.hidden(p, DVec3::Y, &objects))
                    .sum::<DVec3>()
            })
        });
        group.bench_function(format!("brute force, face {n}"), |b| {
            b.iter(|| {
                points
                    .iter()
                    .map(|&p| unhidden_irradiance(&cube, p, DVec3::Y, &objects))
                    .sum::<DVec3>()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
