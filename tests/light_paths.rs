//! Light paths between near objects (`light_paths:`), against the brute force
//! (`validation::paths`: each case rendered and judged against `objects_reference`).

mod common;

use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::spec::{load_world, WorldSource};
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::Environment;
use worldproj::validation::paths::{glass_under_a_sun, mirror_beside_matte, sun_world};
use worldproj::world::World;

/// `world` prepared for EWA, baked at `bake` texels a face where it is flat, with its
/// diffuse map.
fn prepared(world: World, bake: usize) -> (Sampler, DiffuseMap) {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    let sampler =
        Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build).unwrap();
    let base = sampler.pyramid().unwrap().base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    (sampler, diffuse)
}

/// A Lambertian ball 0.3 m from a mirror ball in the courtyard: its side facing the mirror
/// is within 2% of the brute force on average (the paper's approximation, every point lit
/// by the whole world, is far off there), and the mirror's pixels that see the Lambertian
/// ball are at least 30 dB (the approximation shows the world behind it instead).
#[test]
fn a_lambertian_ball_beside_a_mirror_matches_the_brute_force() {
    let world = load_world(&WorldSource::new(common::courtyard()), &|_, _| Ok(())).unwrap();
    let (sampler, diffuse) = prepared(world, 128);
    let env = Environment::new(&sampler, &diffuse);
    let c = mirror_beside_matte(&env, 96, 48, 8).unwrap();
    let figures = format!("{c:?}");
    eprintln!("{figures}");
    assert!(c.counts.0 > 50 && c.counts.1 > 20, "{figures}");
    assert!(
        c.ours.relative <= 0.02 && c.paper.relative > 0.04,
        "{figures}"
    );
    assert!(c.ours.second >= 30.0 && c.paper.second < 25.0, "{figures}");
}

/// A glass ball under a small sun that its rays see after two inner reflections: ended by
/// what they may still carry, no 3 x 3 block of the ball is more than 15% darker than the
/// brute force (ended by their weight alone under 1/500, ten are, down to 29%), and the
/// mean is within 1%.
#[test]
fn glass_paths_end_by_what_they_may_still_carry() {
    let (sampler, diffuse) = prepared(sun_world(), 256);
    let env = Environment::new(&sampler, &diffuse);
    let c = glass_under_a_sun(&env, 96, 96, 8).unwrap();
    let figures = format!("{c:?}");
    eprintln!("{figures}");
    assert!(c.counts.0 > 2000, "{figures}");
    assert!(
        c.ours.dark == 0 && c.ours.relative.abs() <= 0.01,
        "{figures}"
    );
}
