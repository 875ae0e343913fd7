//! Near objects: shading under known worlds (furnace, mirror, a sphere smaller than a pixel),
//! compositing, depth and normals, degenerate geometry, and shot validation.

mod common;

use std::path::Path;
use std::sync::Arc;

use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::shot::Shot;
use worldproj::named::Named;
use worldproj::pipeline::objects::{
    composite, render_objects, FrameCamera, ObjectKey, ObjectLayers, ObjectOptions, ObjectPath,
    SceneObject,
};
use worldproj::projection::View;
use worldproj::projection::{LensOptions, ProjectionKind};
use worldproj::scene::mesh::TriMesh;
use worldproj::scene::{Instance, MeshShape, Placement, Shape};
use worldproj::shading::chrome::ChromeTable;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::glass::{glass_lookups, MAX_INTERNAL_BOUNCES};
use worldproj::shading::{Environment, GlassMode, Light, LightPaths, Material, RayCone};
use worldproj::validation::objects::{glass_sphere_radiance, sphere_reference, RefSphere};
use worldproj::world::{Image, World};

/// A world from a function of direction, prepared for EWA at a modest bake size.
fn prepared(
    f: impl Fn(DVec3) -> Vec3 + Send + Sync + 'static,
    bake: usize,
) -> (Sampler, DiffuseMap) {
    let world = World::Function(Arc::new(f));
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    let sampler =
        Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build).unwrap();
    let diffuse = DiffuseMap::compute(
        sampler.pyramid().unwrap().base(),
        DiffuseMethod::default(),
        32,
    );
    (sampler, diffuse)
}

fn perspective(fov: f64, w: usize, h: usize, world_from_view: DMat3) -> View {
    let o = LensOptions {
        fov: Some(fov),
        ..LensOptions::default()
    };
    View::new(
        ProjectionKind::Perspective
            .flat(&o, w as f64 / h as f64)
            .unwrap(),
        world_from_view,
    )
}

fn object(shape: Shape, material: Material, position: DVec3, rotation: DQuat) -> SceneObject {
    SceneObject {
        name: "o".into(),
        shape,
        material,
        path: ObjectPath::new(&[ObjectKey {
            frame: 1.0,
            position,
            rotation,
            scale: DVec3::ONE,
        }]),
    }
}

fn env_material(dc: f32, sc: f32, roughness: f64) -> Material {
    Material::Env {
        diffuse: Vec3::splat(dc),
        specular: Vec3::splat(sc),
        roughness,
        ior: None,
    }
}

fn render(
    objects: &[SceneObject],
    sampler: &Sampler,
    diffuse: &DiffuseMap,
    view: View,
    w: usize,
    h: usize,
) -> ObjectLayers {
    render_paths(objects, sampler, diffuse, view, w, h, LightPaths::default())
}

/// [`render`] with light paths `paths` between the objects.
fn render_paths(
    objects: &[SceneObject],
    sampler: &Sampler,
    diffuse: &DiffuseMap,
    view: View,
    w: usize,
    h: usize,
    paths: LightPaths,
) -> ObjectLayers {
    let env = Environment::new(sampler, diffuse);
    let cam = move |_t: f64| {
        Ok(FrameCamera {
            view,
            eye: DVec3::ZERO,
        })
    };
    render_objects(
        objects,
        &env,
        &cam,
        1.0,
        None,
        w,
        h,
        None,
        &ObjectOptions {
            light_paths: paths,
            ..ObjectOptions::default()
        },
    )
    .unwrap()
}

fn assert_finite(l: &ObjectLayers) {
    for i in 0..l.colour.len() {
        assert!(
            l.colour[i].is_finite() && l.alpha[i].is_finite(),
            "pixel {i}"
        );
        assert!(
            (0.0..=1.0).contains(&l.alpha[i]),
            "alpha {} at {i}",
            l.alpha[i]
        );
        assert!(l.normal[i].is_finite(), "normal at {i}");
        assert!(l.depth[i].is_finite() || l.alpha[i] == 0.0, "depth at {i}");
        assert!(!l.depth[i].is_nan());
    }
}

/// A mesh with what goes wrong in real files: a zero-area triangle, and vertex normals that
/// point away from a viewer in front.
fn awkward_mesh() -> TriMesh {
    let p = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
    TriMesh {
        positions: vec![
            p(-1.0, -1.0, 0.0),
            p(1.0, -1.0, 0.0),
            p(0.0, 1.0, 0.0),
            p(0.5, 0.5, 0.0),
            p(0.5, 0.5, 0.0),
            p(0.5, 0.5, 0.0),
        ],
        normals: vec![
            p(0.0, 0.0, 1.0),
            p(0.0, 0.0, -1.0),
            Vec3::new(0.99, 0.0, -0.141).normalize(),
            p(0.0, 0.0, 1.0),
            p(0.0, 0.0, 1.0),
            p(0.0, 0.0, 1.0),
        ],
        triangles: vec![[0, 1, 2], [3, 4, 5]],
    }
}

/// A sphere, a plane seen almost edge on and the awkward mesh, all of material `m`, for the
/// view `perspective(60.0, 96, 64, DMat3::from_rotation_x(-0.05))`: grazing hits, degenerate
/// triangles and silhouettes.
fn three_shapes(m: &Material) -> Vec<SceneObject> {
    vec![
        object(
            Shape::Sphere { radius: 1.0 },
            m.clone(),
            DVec3::new(-1.2, 0.3, -5.0),
            DQuat::IDENTITY,
        ),
        object(
            Shape::Plane {
                size: DVec2::new(40.0, 40.0),
            },
            m.clone(),
            DVec3::new(0.0, -0.6, -20.0),
            DQuat::IDENTITY,
        ),
        object(
            Shape::Mesh(Arc::new(MeshShape::new(awkward_mesh()))),
            m.clone(),
            DVec3::new(1.5, 0.4, -6.0),
            DQuat::from_rotation_y(0.3),
        ),
    ]
}

#[test]
fn furnace_shows_dc_plus_sc_times_l_everywhere() {
    // Under a constant world of radiance L, D = L and S = L for every cone: an Env material
    // shows (dc + sc) L at every covered pixel, for every roughness, at grazing hits and on
    // degenerate normals; the composite is L (1 + alpha (dc + sc - 1)). The objects are
    // shaded each as if alone (`light_paths: (bounces: 0, occlusion: false)`): seeing and
    // shadowing each other, they would not be a furnace.
    let l = Vec3::new(0.5, 1.0, 2.0);
    let (sampler, diffuse) = prepared(move |_| l, 64);
    let (w, h) = (96, 64);
    // Looking almost along the plane: grazing hits.
    let view = perspective(60.0, w, h, DMat3::from_rotation_x(-0.05));
    for (dc, sc, rough) in [
        (0.8, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.3, 0.6, 0.25),
        (0.1, 0.7, 1.0),
    ] {
        let m = env_material(dc, sc, rough);
        let objects = three_shapes(&m);
        let layers = render_paths(&objects, &sampler, &diffuse, view, w, h, LightPaths::NONE);
        assert_finite(&layers);
        let k = dc + sc;
        let mut covered = 0;
        for i in 0..w * h {
            let a = layers.alpha[i];
            let want = l * (k * a);
            let got = layers.colour[i];
            assert!(
                (got - want).abs().max_element() <= 2e-3 * want.max_element().max(1e-3),
                "dc {dc} sc {sc} r {rough}: pixel {i} alpha {a}: {got} vs {want}"
            );
            covered += (a > 0.0) as usize;
        }
        assert!(covered > w * h / 4, "the objects cover {covered} pixels");
        let bg = Image::from_fn(w, h, |_, _| l);
        let comp = composite(&bg, &layers);
        for i in 0..w * h {
            let want = l * (1.0 + layers.alpha[i] * (k - 1.0));
            assert!((comp.pixels[i] - want).abs().max_element() < 2e-3 * want.max_element());
        }
    }
}

#[test]
fn fresnel_weights_the_reflection_by_the_view_angle() {
    // Under a constant world L a sphere of `Env(ior: n)` shows F(theta) L, where theta is the
    // angle between the pixel's ray and the sphere's normal there (both from the textbook
    // hit), F the dielectric reflectance by Fresnel's equations written out here: ((n - 1) /
    // (n + 1))^2 face on, rising to 1 at the rim. `ior: 1` reflects nothing.
    use worldproj::io::shot::Shot;
    let l = Vec3::new(0.5, 1.0, 2.0);
    let (sampler, diffuse) = prepared(move |_| l, 64);
    let (w, h) = (96, 96);
    let view = perspective(40.0, w, h, DMat3::IDENTITY);
    let c = DVec3::new(0.0, 0.0, -4.0);
    let fresnel = |cos_i: f64, n: f64| {
        let cos_t = (1.0 - (1.0 - cos_i * cos_i) / (n * n)).sqrt();
        let rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
        let rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
        0.5 * (rs * rs + rp * rp)
    };
    for n in [1.0, 1.5, 2.4] {
        // The shot file's spelling: `specular` is white unless given.
        let text = shot_with_objects(&format!(
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(ior: {n:?}), keys: [(frame: 1)]),"#
        ));
        let shot = Shot::parse(&common::repo().join("shots/t.ron"), &text).unwrap();
        let m = shot.objects[0].material.clone();
        let ball = object(Shape::Sphere { radius: 1.0 }, m, c, DQuat::IDENTITY);
        let layers = render(std::slice::from_ref(&ball), &sampler, &diffuse, view, w, h);
        assert_finite(&layers);
        let (mut checked, mut rim) = (0, 0.0f64);
        for y in 0..h {
            for x in 0..w {
                let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
                let d = view.dir_from_uv(uv).unwrap();
                let Some(p) = sphere_hit(d, c, 1.0) else {
                    continue;
                };
                let cos = (p - c).normalize().dot(-d);
                // Away from the rim, where the view angle is nearly one over the pixel.
                if cos < 0.3 || layers.alpha[y * w + x] < 1.0 {
                    continue;
                }
                let want = l * fresnel(cos, n) as f32;
                let got = layers.colour[y * w + x];
                assert!(
                    (got - want).abs().max_element() <= 2e-3 * l.max_element(),
                    "ior {n}, cos {cos:.3}: {got} vs {want}"
                );
                checked += 1;
                rim = rim.max(fresnel(cos, n));
            }
        }
        assert!(checked > 1000, "{checked} pixels checked");
        if n > 1.0 {
            // The check spans the rise: face on ((n-1)/(n+1))^2, near the rim far more.
            assert!(
                rim > 1.5 * ((n - 1.0) / (n + 1.0)).powi(2),
                "ior {n}: {rim}"
            );
        }
    }
}

#[test]
fn chrome_parses_with_and_without_its_table() {
    use worldproj::shading::chrome::ChromeTable;
    let parse = |m: &str| {
        let text = shot_with_objects(&format!(
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: {m}, keys: [(frame: 1)]),"#
        ));
        Shot::parse(&common::repo().join("shots/t.ron"), &text)
            .unwrap()
            .objects[0]
            .material
            .clone()
    };
    match parse("Chrome()") {
        Material::Chrome { table, highlights } => {
            assert_eq!(*table, ChromeTable::preset());
            assert!(highlights);
        }
        m => panic!("{m:?}"),
    }
    match parse(
        "Chrome(table: [(-10.0, (0.1, 0.2, 0.3)), (30.0, (1.0, 2.0, 3.0))], highlights: false)",
    ) {
        Material::Chrome { table, highlights } => {
            assert!(!highlights);
            assert!(
                (table.at(10.0) - Vec3::new(0.55, 1.1, 1.65))
                    .abs()
                    .max_element()
                    < 1e-6
            );
            assert_eq!(table.at(-50.0), Vec3::new(0.1, 0.2, 0.3));
        }
        m => panic!("{m:?}"),
    }
}

#[test]
fn chrome_of_one_colour_is_that_colour_everywhere() {
    // Whatever the shape, the curvature or the angle, a one-entry table reads its colour:
    // premultiplied, colour = c alpha at every pixel, edges included.
    use worldproj::shading::chrome::ChromeTable;
    let (sampler, diffuse) = prepared(|d| Vec3::splat(1.0 + d.y as f32), 64);
    let c = Vec3::new(0.9, 0.4, 1.7);
    let chrome = Material::Chrome {
        table: Arc::new(ChromeTable::new(&[(20.0, c)]).unwrap()),
        highlights: false,
    };
    let (w, h) = (96, 64);
    let view = perspective(60.0, w, h, DMat3::from_rotation_x(-0.05));
    let objects = three_shapes(&chrome);
    let layers = render(&objects, &sampler, &diffuse, view, w, h);
    assert_finite(&layers);
    let mut covered = 0;
    for i in 0..w * h {
        let want = c * layers.alpha[i];
        assert!(
            (layers.colour[i] - want).abs().max_element() <= 1e-4,
            "pixel {i}: {} vs {want}",
            layers.colour[i]
        );
        covered += (layers.alpha[i] > 0.0) as usize;
    }
    assert!(covered > w * h / 4, "{covered}");
}

#[test]
fn chrome_splits_at_the_reflected_horizon_of_a_mirror_wall() {
    // A wall facing the camera reflects each ray with its elevation unchanged, so a table that
    // steps from A to B at elevation 0 shows A below the camera's horizon and B above it. The
    // two rows beside the horizon (their centres half a pixel from it) are the same blend,
    // mirrored, and every row further than the filter's radius is A or B exactly.
    use worldproj::shading::chrome::ChromeTable;
    let (sampler, diffuse) = prepared(|_| Vec3::ONE, 64);
    let (a, b) = (Vec3::new(0.2, 0.1, 0.0), Vec3::new(0.5, 0.8, 2.0));
    let table = ChromeTable::new(&[(-1e-6, a), (1e-6, b)]).unwrap();
    let wall = object(
        Shape::Plane {
            size: DVec2::new(60.0, 60.0),
        },
        Material::Chrome {
            table: Arc::new(table),
            highlights: false,
        },
        DVec3::new(0.0, 0.0, -5.0),
        DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
    );
    let (w, h) = (40, 32);
    let view = perspective(50.0, w, h, DMat3::IDENTITY);
    let layers = render(std::slice::from_ref(&wall), &sampler, &diffuse, view, w, h);
    let at = |x: usize, y: usize| layers.colour[y * w + x];
    for x in 0..w {
        for y in 0..h {
            assert_eq!(layers.alpha[y * w + x], 1.0);
            let want = match y {
                y if y + 2 < h / 2 => b,
                y if y > h / 2 + 1 => a,
                _ => continue,
            };
            assert!(
                (at(x, y) - want).abs().max_element() < 1e-5,
                "({x}, {y}): {}",
                at(x, y)
            );
        }
        let (above, below) = (at(x, h / 2 - 1), at(x, h / 2));
        // above = t b + (1 - t) a and below = t a + (1 - t) b, with one t in (1/2, 1).
        let t = (above - a).x / (b - a).x;
        assert!(t > 0.55 && t < 0.999, "({x}): t {t}");
        for (got, want) in [
            (above, b * t + a * (1.0 - t)),
            (below, a * t + b * (1.0 - t)),
        ] {
            assert!(
                (got - want).abs().max_element() < 1e-4,
                "({x}): {got} vs {want}"
            );
        }
    }
}

/// The first hit of a ray from the origin on a sphere, by the textbook quadratic (independent
/// of the renderer's form).
fn sphere_hit(d: DVec3, c: DVec3, r: f64) -> Option<DVec3> {
    let b = d.dot(c);
    let disc = b * b - (c.length_squared() - r * r);
    (disc >= 0.0).then(|| d * (b - disc.sqrt()))
}

#[test]
fn mirror_sphere_shows_the_world_in_the_reflected_direction() {
    let (sampler, diffuse) = prepared(smooth_world, 256);
    let (w, h) = (80, 80);
    let view = perspective(30.0, w, h, DMat3::IDENTITY);
    let c = DVec3::new(0.2, -0.1, -5.0);
    let objects = vec![object(
        Shape::Sphere { radius: 1.0 },
        env_material(0.0, 1.0, 0.0),
        c,
        DQuat::IDENTITY,
    )];
    let layers = render(&objects, &sampler, &diffuse, view, w, h);
    let checked = interior_pixels(view, (w, h), c, &layers, |x, y, d, n, got| {
        let r = d - n * (2.0 * d.dot(n));
        let want = smooth_world(r);
        assert!(
            (got - want).abs().max_element() < 5e-3,
            "pixel {x},{y}: {got} vs {want}"
        );
    });
    assert!(checked > 1000, "{checked} interior pixels checked");
}

/// Calls `f(x, y, dir, normal, colour)` for each pixel of `layers` (a `w x h` render through
/// `view` from the origin) whose centre's ray meets the unit sphere at `c` facing the viewer
/// (the normal within 60 degrees of the ray) and is wholly covered; returns how many.
fn interior_pixels(
    view: View,
    (w, h): (usize, usize),
    c: DVec3,
    layers: &ObjectLayers,
    mut f: impl FnMut(usize, usize, DVec3, DVec3, Vec3),
) -> usize {
    let mut checked = 0;
    for y in 0..h {
        for x in 0..w {
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let d = view.dir_from_uv(uv).unwrap();
            let Some(p) = sphere_hit(d, c, 1.0) else {
                continue;
            };
            let n = (p - c).normalize();
            if n.dot(-d) < 0.5 || layers.alpha[y * w + x] < 1.0 {
                continue;
            }
            f(x, y, d, n, layers.colour[y * w + x]);
            checked += 1;
        }
    }
    checked
}

#[test]
fn a_sphere_within_one_pixel_reflects_the_worlds_mean() {
    // A mirror sphere about a pixel across sees nearly the whole sphere of directions: its
    // colour over its coverage is about the world's mean (a checker of 1 and 0.05: 0.525).
    let cells = 16;
    let checker = worldproj::validation::worlds::checker(cells);
    let (sampler, diffuse) = prepared(move |d| checker(d), 128);
    let (w, h) = (33, 33);
    let view = perspective(20.0, w, h, DMat3::IDENTITY);
    // One pixel spans 20/33 degrees; a sphere of that angular diameter at distance 100.
    let r = 100.0 * (20.0f64 / 33.0 / 2.0).to_radians().tan();
    let objects = vec![object(
        Shape::Sphere { radius: r },
        env_material(0.0, 1.0, 0.0),
        DVec3::new(0.0, 0.0, -100.0),
        DQuat::IDENTITY,
    )];
    let layers = render(&objects, &sampler, &diffuse, view, w, h);
    assert_finite(&layers);
    let (mut colour, mut alpha) = (Vec3::ZERO, 0.0);
    for i in 0..w * h {
        colour += layers.colour[i];
        alpha += layers.alpha[i];
    }
    let want = sub_pixel_disc_coverage(r / 100.0, 20.0, w);
    // The disc is pi/4 of a pixel's area less 2% (0.770: its diameter is a pixel's share of
    // the field's angle, and at the image's centre a pixel subtends 1 / 1.010 of that share,
    // tan(10 degrees) over 10 degrees in radians); weighed by the pixel filter of each pixel
    // it falls in, 0.771 (`sub_pixel_disc_coverage`). The renderer finds coverage with
    // 12 x 12 probes a supersampled pixel: over 40 seeds its total is 0.776 with a standard
    // deviation of 0.029 (3.8%), so this seed's must be within 15% (4 deviations); with
    // 48 x 48 probes the deviation is 0.004 (0.5%), and the total within 2%. A sphere of
    // twice the area, or one the probes miss, is off by half of it or all of it.
    assert!(
        (alpha as f64 - want).abs() < 0.15 * want,
        "total coverage {alpha}, want {want:.4}"
    );
    let fine = ObjectOptions {
        cover_grid: 48,
        ..ObjectOptions::default()
    };
    let env = Environment::new(&sampler, &diffuse);
    let cam = move |_t: f64| {
        Ok(FrameCamera {
            view,
            eye: DVec3::ZERO,
        })
    };
    let finer = render_objects(&objects, &env, &cam, 1.0, None, w, h, None, &fine).unwrap();
    let fine_alpha: f32 = finer.alpha.iter().sum();
    assert!(
        (fine_alpha as f64 - want).abs() < 0.02 * want,
        "total coverage with 48 x 48 probes {fine_alpha}, want {want:.4}"
    );
    // Every latitude band of the checker averages 0.525, and a mirror sphere seen from afar
    // reflects the sphere of directions about evenly (on this code 0.5252).
    let mean = colour / alpha;
    for c in mean.to_array() {
        assert!((c - 0.525).abs() < 0.02, "mean reflected colour {mean}");
    }
}

/// The sum over a `w x w` image's pixels of the pixel filter's coverage of the disc a sphere
/// of angular radius `asin(sin_half)` makes straight ahead, through a perspective view of
/// horizontal field `fov` degrees (`w` odd, so the disc is centred on the middle pixel):
/// the disc's area in pixels, weighted at each point by the sum of the normalised kernels of
/// the pixels around it, by quadrature on a fine grid.
fn sub_pixel_disc_coverage(sin_half: f64, fov: f64, w: usize) -> f64 {
    use worldproj::filter::kernel::pixel_weight;
    assert!(w % 2 == 1);
    // The silhouette is the circle of radius tan(alpha) on the image plane at distance 1,
    // where a pixel is 2 tan(fov / 2) / w.
    let tan_alpha = sin_half / (1.0 - sin_half * sin_half).sqrt();
    let rho = tan_alpha * w as f64 / (2.0 * (fov / 2.0).to_radians().tan());
    // The kernel's integral over its unit disc, numerically.
    let grid = 400;
    let cell = 2.0 / grid as f64;
    let mut k_sum = 0.0;
    for j in 0..grid {
        for i in 0..grid {
            let (x, y) = (
                -1.0 + (i as f64 + 0.5) * cell,
                -1.0 + (j as f64 + 0.5) * cell,
            );
            k_sum += pixel_weight(x * x + y * y) * cell * cell;
        }
    }
    let step = 2.0 * rho / grid as f64;
    let mut total = 0.0;
    for j in 0..grid {
        for i in 0..grid {
            let (x, y) = (
                -rho + (i as f64 + 0.5) * step,
                -rho + (j as f64 + 0.5) * step,
            );
            if x * x + y * y > rho * rho {
                continue;
            }
            // The pixels whose filter reaches (x, y): centres at integer offsets.
            let mut weight = 0.0;
            for cy in -2i32..=2 {
                for cx in -2i32..=2 {
                    let (dx, dy) = (x - cx as f64, y - cy as f64);
                    weight += pixel_weight(dx * dx + dy * dy);
                }
            }
            total += weight / k_sum * step * step;
        }
    }
    total
}

#[test]
fn compositing_is_premultiplied_over() {
    let (w, h) = (4, 1);
    let bg = Image::from_fn(w, h, |x, _| Vec3::new(0.1 + x as f32, 2.0, 1e-7));
    let fg = ObjectLayers {
        width: w,
        height: h,
        colour: vec![
            Vec3::ZERO,
            Vec3::new(0.3, 0.2, 0.1),
            Vec3::splat(0.25),
            Vec3::ZERO,
        ],
        alpha: vec![0.0, 1.0, 0.5, 0.0],
        depth: vec![f32::INFINITY, 2.0, 3.0, f32::INFINITY],
        normal: vec![Vec3::ZERO; 4],
        shadow: None,
        supersampled: 0,
        times: Default::default(),
    };
    let c = composite(&bg, &fg);
    // Alpha 0: the background, bit for bit.
    assert_eq!(
        c.pixels[0].to_array().map(f32::to_bits),
        bg.pixels[0].to_array().map(f32::to_bits)
    );
    assert_eq!(
        c.pixels[3].to_array().map(f32::to_bits),
        bg.pixels[3].to_array().map(f32::to_bits)
    );
    // Alpha 1: the background is gone.
    assert_eq!(c.pixels[1], Vec3::new(0.3, 0.2, 0.1));
    // Half covered: the blend.
    let want = Vec3::splat(0.25) + bg.pixels[2] * 0.5;
    assert!((c.pixels[2] - want).abs().max_element() < 1e-7);
}

#[test]
fn a_silhouette_is_filtered_and_depth_is_distance_along_the_ray() {
    // A plane facing the camera at 5 m whose edge passes through the middle column of
    // pixels: that column is half covered, the columns beyond are empty or full, and Z is
    // the distance along each ray, 5 / |d.z|.
    let (sampler, diffuse) = prepared(|_| Vec3::ONE, 32);
    let (w, h) = (33, 33);
    let view = perspective(40.0, w, h, DMat3::IDENTITY);
    // The plane faces +Y; turned by +90 degrees about X it faces +Z, the camera. Its right
    // edge sits at x = 0.
    let plane = object(
        Shape::Plane {
            size: DVec2::new(20.0, 20.0),
        },
        env_material(0.5, 0.0, 0.0),
        DVec3::new(-10.0, 0.0, -5.0),
        DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
    );
    let layers = render(&[plane], &sampler, &diffuse, view, w, h);
    assert_finite(&layers);
    for y in 0..h {
        let a = |x: usize| layers.alpha[y * w + x];
        assert!(
            (a(16) - 0.5).abs() < 0.05,
            "row {y}: middle alpha {}",
            a(16)
        );
        assert_eq!(a(0), 1.0);
        assert_eq!(a(w - 1), 0.0);
        for x in 0..16 {
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let d = view.dir_from_uv(uv).unwrap();
            let z = layers.depth[y * w + x] as f64;
            if a(x) == 1.0 {
                assert!(
                    (z - 5.0 / d.z.abs()).abs() < 1e-5 * z,
                    "pixel {x},{y}: Z {z}"
                );
                let n = layers.normal[y * w + x];
                assert!((n - Vec3::Z).length() < 1e-6, "normal {n}");
            }
        }
        assert_eq!(layers.depth[y * w + w - 1], f32::INFINITY);
    }
    // A plane filling the frame: the centre pixel looks straight at it, 5 m away.
    let wall = object(
        Shape::Plane {
            size: DVec2::new(100.0, 100.0),
        },
        env_material(0.5, 0.0, 0.0),
        DVec3::new(0.0, 0.0, -5.0),
        DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2),
    );
    let layers = render(&[wall], &sampler, &diffuse, view, w, h);
    assert_eq!(layers.depth[16 * w + 16], 5.0);
    assert!(layers.alpha.iter().all(|&a| a == 1.0));
}

fn shot_with_objects(objects: &str) -> String {
    format!(
        r#"Shot(
    name: "t",
    world: Sky(()),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1)]),
    resolution: (32, 16),
    frames: (1, 1),
    output: "out.exr",
    objects: [
{objects}
    ],
)"#
    )
}

fn parse_err(objects: &str) -> String {
    let dir = common::repo().join("shots");
    let text = shot_with_objects(objects);
    match Shot::parse(&dir.join("t.ron"), &text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_objects_are_refused_at_their_place() {
    let sphere = |radius: &str, extra: &str| {
        format!(
            r#"        (name: "ball", shape: Sphere(radius: {radius}), material: Env(diffuse: (0.5, 0.5, 0.5)), keys: [(frame: 1{extra})]),"#
        )
    };
    let cases: Vec<(String, &str, &str)> = vec![
        (sphere("-1.0", ""), "radius must be positive", "radius: -1.0"),
        (sphere("0.0", ""), "radius must be positive", "radius: 0.0"),
        (sphere("1.0", ", scale: 0.0"), "scale must be positive", "frame: 1, scale: 0.0"),
        (sphere("1.0", ", scale: (1.0, 0.0, 1.0)"), "scale must be positive", "frame: 1, scale: (1.0"),
        (sphere("1.0", ", colour: 1"), "colour", "colour: 1"),
        (sphere("inf", ""), "finite", "inf)"),
        (sphere("NaN", ""), "finite", "NaN)"),
        (
            r#"        (name: "m", shape: Mesh(path: "../assets/models/nothing.glb"), material: Env(), keys: [(frame: 1)]),"#.into(),
            "nothing.glb does not exist",
            "path:",
        ),
        (
            r#"        (name: "p", shape: Plane(size: (1.0, -2.0)), material: Env(), keys: [(frame: 1)]),"#.into(),
            "size must be positive",
            "size:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(roughness: 1.5), keys: [(frame: 1)]),"#.into(),
            "roughness must be from 0 to 1",
            "roughness:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(specular: (1.0, -1.0, 1.0)), keys: [(frame: 1)]),"#.into(),
            "must be from 0 to 1 per channel",
            "specular:",
        ),
        // Step 10: a reflectance over 1 (1e38 wrote +inf into float frames).
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(specular: (1e38, 1.0, 1.0)), keys: [(frame: 1)]),"#.into(),
            "specular (100000000000000000000000000000000000000, 1, 1) must be from 0 to 1 per channel",
            "specular:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(diffuse: (0.5, 1.5, 0.5)), keys: [(frame: 1)]),"#.into(),
            "diffuse (0.5, 1.5, 0.5) must be from 0 to 1 per channel",
            "diffuse:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Chrome(table: [(0.0, (1e30, 1.0, 1.0))]), keys: [(frame: 1)]),"#.into(),
            "chrome table: entry 0: colour",
            "table:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(ior: 0.5), keys: [(frame: 1)]),"#.into(),
            "ior (a refractive index) must be from 1 to 4",
            "ior:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(ior: NaN), keys: [(frame: 1)]),"#.into(),
            "finite",
            "NaN)",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Chrome(table: [(10.0, (1.0, 1.0, 1.0)), (5.0, (1.0, 1.0, 1.0))]), keys: [(frame: 1)]),"#.into(),
            "chrome table: entry 1: elevation 5 does not increase from 10",
            "table:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Chrome(table: []), keys: [(frame: 1)]),"#.into(),
            "needs at least one",
            "table:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Chrome(table: [(100.0, (1.0, 1.0, 1.0))]), keys: [(frame: 1)]),"#.into(),
            "not from -90 to 90",
            "table:",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Chrome(gloss: 1.0), keys: [(frame: 1)]),"#.into(),
            "gloss",
            "gloss:",
        ),
        (
            r#"        (name: "g", shape: Sphere(radius: 1.0), material: Glass(ior: 0.8), keys: [(frame: 1)]),"#.into(),
            "ior (a refractive index) must be from 1 to 4",
            "ior:",
        ),
        (
            r#"        (name: "g", shape: Sphere(radius: 1.0), material: Glass(tint: (1.0, 2.0, 1.0)), keys: [(frame: 1)]),"#.into(),
            "tint (1, 2, 1) must be from 0 to 1",
            "tint:",
        ),
        (
            r#"        (name: "g", shape: Sphere(radius: 1.0), material: Glass(mode: curved), keys: [(frame: 1)]),"#.into(),
            "curved",
            "curved)",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(), keys: []),"#.into(),
            "needs at least one key",
            "keys: []",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(), keys: [(frame: 2), (frame: 1)]),"#.into(),
            "not after the previous key",
            "frame: 1)]",
        ),
        (
            r#"        (name: "b", shape: Sphere(radius: 1.0), material: Env(), keys: [(frame: 1, yaw: 0), (frame: 9, yaw: 200)]),"#.into(),
            "shorter way",
            "frame: 9",
        ),
        (
            format!("{}\n{}", sphere("1.0", ""), sphere("2.0", "")),
            "another object has this name",
            "name: \"ball\", shape: Sphere(radius: 2.0)",
        ),
        (
            r#"        (name: "b", shape: Cube(size: 1.0), material: Env(), keys: [(frame: 1)]),"#.into(),
            "Cube",
            "Cube(",
        ),
    ];
    for (objects, want, at) in cases {
        let msg = parse_err(&objects);
        assert!(
            msg.contains(want),
            "{objects}\n -> {msg}\n (wanted {want:?})"
        );
        // The place is file:line:column of `at` in the shot's text: the field the message
        // names, or the value a parse refuses, or the key or object it is about.
        let text = shot_with_objects(&objects);
        let pos = text.find(&objects).unwrap()
            + objects
                .find(at)
                .unwrap_or_else(|| panic!("{at:?} is not in {objects}"));
        let line = text[..pos].matches('\n').count() + 1;
        let column = pos - text[..pos].rfind('\n').map_or(0, |i| i + 1) + 1;
        let place = format!("t.ron:{line}:{column}: ");
        assert!(msg.contains(&place), "{msg}\n (wanted the place {place:?})");
    }
}

#[test]
fn broken_models_are_named_with_the_shots_place() {
    let dir = tempfile::tempdir().unwrap();
    let models = common::repo().join("assets/models/invalid");
    for name in ["empty.obj", "malformed.obj", "empty.ply"] {
        let text = shot_with_objects(&format!(
            r#"        (name: "m", shape: Mesh(path: "{}"), material: Env(), keys: [(frame: 1)]),"#,
            models.join(name).display()
        ));
        let shot_path = dir.path().join("t.ron");
        std::fs::write(&shot_path, &text).unwrap();
        let shot = Shot::load(&shot_path).unwrap();
        let err = worldproj::scheduler::load_objects(&shot)
            .unwrap_err()
            .to_string();
        assert!(err.contains(name), "{err}");
        assert!(
            err.starts_with(&format!("{}:9:", shot_path.display())),
            "{err}"
        );
    }
}

#[test]
fn layered_frames_read_back_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("s.ron");
    let model = common::repo().join("assets/models/box.obj");
    let text = format!(
        r#"Shot(
    name: "s",
    world: File(path: "{}", projection: equirect),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1)]),
    resolution: (48, 32),
    frames: (1, 1),
    output: "{}/s.exr",
    objects: [
        (name: "box", shape: Mesh(path: "{}"), material: Env(diffuse: (0.5, 0.5, 0.5), specular: (0.5, 0.5, 0.5)),
         keys: [(frame: 1, position: (0.0, 0.0, -3.0), yaw: 30, pitch: 20)]),
    ],
)"#,
        common::courtyard().display(),
        dir.path().display(),
        model.display()
    );
    std::fs::write(&shot, text).unwrap();
    common::worldproj_ok(&["render", shot.to_str().unwrap(), "--quiet"]);
    let frame = dir.path().join("s.exr");
    let mut names = worldproj::io::image_file::channel_names(&frame).unwrap();
    names.sort();
    let mut want = vec![
        "A",
        "B",
        "G",
        "N.X",
        "N.Y",
        "N.Z",
        "R",
        "Z",
        "background.B",
        "background.G",
        "background.R",
        "objects.A",
        "objects.B",
        "objects.G",
        "objects.R",
    ];
    want.sort();
    assert_eq!(names, want);
    // An independent reader (OpenEXR's own exrheader) sees the same names, colour and alpha
    // as half float, depth and normals as 32-bit float.
    if common::have_tool("exrheader", "layered_frames_read_back_by_name", "openexr") {
        let out = std::process::Command::new("exrheader")
            .arg(&frame)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        for name in &want {
            let line = text
                .lines()
                .find(|l| l.trim_start().starts_with(&format!("{name},")))
                .unwrap_or_else(|| panic!("exrheader lists no channel {name}:\n{text}"));
            let float = matches!(*name, "Z" | "N.X" | "N.Y" | "N.Z");
            let kind = if float {
                "32-bit floating-point"
            } else {
                "16-bit floating-point"
            };
            assert!(line.contains(kind), "{line}");
        }
    }
    // The frame reads as its composite; a second render with --skip-existing knows it.
    let img = worldproj::io::image_file::read_image(&frame).unwrap();
    assert_eq!((img.width, img.height), (48, 32));
    let out = common::worldproj_ok(&["render", shot.to_str().unwrap(), "--skip-existing"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 skipped"));
}

/// The shipped shots with objects load to what their files say: each object's name, shape
/// and material, the lights; and each model to as many triangles, within the same bounds, as
/// an independent reading of its file finds (an OBJ's `v` and `f` lines, a glTF binary's
/// index count and its POSITION accessor's `min` and `max`).
#[test]
fn shots_with_objects_parse() {
    let env = |dc: f32, sc: Vec3| Material::Env {
        diffuse: Vec3::splat(dc),
        specular: sc,
        roughness: 0.0,
        ior: None,
    };
    let chrome = |highlights| Material::Chrome {
        table: Arc::new(ChromeTable::preset()),
        highlights,
    };
    let glass = |ior, tint| Material::Glass {
        ior,
        tint,
        mode: GlassMode::Traced,
    };
    let sphere = |radius| Some(radius);
    let suzanne = "assets/models/suzanne.glb";
    let gem = "assets/models/gem.obj";
    #[allow(clippy::type_complexity)]
    let shots: [(&str, Vec<(&str, Option<f64>, Option<&str>, Material)>); 4] = [
        (
            "plate4_spheres",
            vec![
                ("lambertian", sphere(1.0), None, env(0.8, Vec3::ZERO)),
                ("half", sphere(1.0), None, env(0.4, Vec3::splat(0.5))),
                ("mirror", sphere(1.0), None, env(0.0, Vec3::ONE)),
            ],
        ),
        (
            "chrome_suzanne",
            vec![(
                "suzanne",
                None,
                Some(suzanne),
                env(0.02, Vec3::new(0.9, 0.9, 0.92)),
            )],
        ),
        (
            "chrome_robot",
            vec![
                ("head", None, Some(suzanne), chrome(true)),
                // Chrome() shows highlights unless told not to.
                ("ball", sphere(0.4), None, chrome(true)),
            ],
        ),
        (
            "glass",
            vec![
                ("ball", sphere(0.8), None, glass(1.5, Vec3::ONE)),
                (
                    "gem",
                    None,
                    Some(gem),
                    glass(1.8, Vec3::new(0.85, 0.97, 0.9)),
                ),
            ],
        ),
    ];
    for (name, want) in shots {
        let shot = Shot::load(&common::repo().join("shots").join(format!("{name}.ron"))).unwrap();
        assert!(Path::new(&shot.path).exists());
        // Their models read, and traced glass finds its meshes closed.
        let objects = worldproj::scheduler::load_objects(&shot).unwrap();
        assert_eq!(objects.len(), want.len(), "{name}");
        for (o, (oname, radius, model, material)) in objects.iter().zip(want) {
            assert_eq!(o.name, oname, "{name}");
            assert_eq!(o.material, material, "{name}: {oname}");
            match (&o.shape, radius, model) {
                (Shape::Sphere { radius: r }, Some(want), None) => assert_eq!(*r, want),
                (Shape::Mesh(m), None, Some(file)) => {
                    let (triangles, lo, hi) = common::model_by_hand(&common::repo().join(file));
                    assert_eq!(m.mesh.triangles.len(), triangles, "{file}");
                    let (min, max) = m.mesh.bounds().unwrap();
                    assert!(
                        (min - lo).abs().max_element() < 1e-6
                            && (max - hi).abs().max_element() < 1e-6,
                        "{file}: bounds {min}..{max}, the file's {lo}..{hi}"
                    );
                }
                (shape, ..) => panic!("{name}: {oname} is {shape:?}"),
            }
        }
    }
    // The robot's two lights, as written (a direction is the way the light travels).
    let robot = Shot::load(&common::repo().join("shots/chrome_robot.ron")).unwrap();
    match robot.lights.as_slice() {
        [Light::Directional {
            direction,
            colour,
            intensity,
        }, Light::Point {
            position,
            colour: point_colour,
            intensity: point_intensity,
        }] => {
            let written = DVec3::new(-0.5, -0.6, -0.4);
            assert!(direction.cross(written).length() < 1e-9 && direction.dot(written) > 0.0);
            assert_eq!((*colour, *intensity), (Vec3::new(1.0, 0.95, 0.85), 6.0));
            assert_eq!(*position, DVec3::new(2.0, 1.5, -1.0));
            assert_eq!(
                (*point_colour, *point_intensity),
                (Vec3::new(0.8, 0.9, 1.0), 20.0)
            );
        }
        other => panic!("chrome_robot's lights: {other:?}"),
    }
}

#[test]
fn objects_line_up_through_a_fisheye() {
    // The same View renders both levels: through a 180-degree fisheye a sphere straight ahead
    // is covered at the image centre, at distance 5 - 1 = 4, and nothing outside the image
    // circle is drawn.
    let (sampler, diffuse) = prepared(|_| Vec3::ONE, 32);
    let (w, h) = (65, 65);
    let o = LensOptions {
        fov: Some(180.0),
        ..LensOptions::default()
    };
    let view = View::new(
        ProjectionKind::Fisheye.flat(&o, 1.0).unwrap(),
        DMat3::IDENTITY,
    );
    let ball = object(
        Shape::Sphere { radius: 1.0 },
        env_material(0.5, 0.5, 0.0),
        DVec3::new(0.0, 0.0, -5.0),
        DQuat::IDENTITY,
    );
    let layers = render(&[ball], &sampler, &diffuse, view, w, h);
    assert_finite(&layers);
    let centre = 32 * w + 32;
    assert_eq!(layers.alpha[centre], 1.0);
    assert!(
        (layers.depth[centre] - 4.0).abs() < 1e-6,
        "{}",
        layers.depth[centre]
    );
    for y in 0..h {
        for x in 0..w {
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            if view.dir_from_uv(uv).is_none() {
                assert_eq!(
                    layers.alpha[y * w + x],
                    0.0,
                    "pixel {x},{y} outside the circle"
                );
            }
        }
    }
}

/// Every lens sees a sphere where geometry puts it: through perspective, fisheye, dome,
/// Omnimax and lat-long views, a pixel whose centre ray passes well inside the sphere's
/// silhouette (by more than 1.5 pixels' angle) is covered, at the analytic distance along
/// its ray, and a pixel whose ray passes well outside is empty; the sphere is seen in each.
#[test]
fn objects_line_up_through_every_lens() {
    let (sampler, diffuse) = prepared(|d| Vec3::splat(0.5 + 0.5 * d.y as f32), 32);
    let centre = DVec3::new(0.9, 1.2, -5.0);
    let (radius, dist) = (1.0, centre.length());
    let half = (radius / dist).asin();
    let axis = centre / dist;
    let ball = object(
        Shape::Sphere { radius },
        env_material(0.3, 0.6, 0.0),
        centre,
        DQuat::IDENTITY,
    );
    let lenses = [
        (ProjectionKind::Perspective, Some(70.0), 80, 60),
        (ProjectionKind::Fisheye, Some(200.0), 72, 72),
        (ProjectionKind::Dome, None, 72, 72),
        (ProjectionKind::Omnimax, None, 96, 72),
        (ProjectionKind::Equirect, None, 128, 64),
    ];
    for (kind, fov, w, h) in lenses {
        let o = LensOptions {
            fov,
            ..LensOptions::default()
        };
        let view = View::new(kind.flat(&o, w as f64 / h as f64).unwrap(), DMat3::IDENTITY);
        let layers = render(std::slice::from_ref(&ball), &sampler, &diffuse, view, w, h);
        assert_finite(&layers);
        let ray = |x: f64, y: f64| view.dir_from_uv(DVec2::new(x / w as f64, y / h as f64));
        let (mut inside, mut outside) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
                let Some(d) = ray(cx, cy) else {
                    continue;
                };
                // The pixel's angular size: the largest angle to a neighbouring centre ray.
                let spread = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                    .iter()
                    .filter_map(|&(ox, oy)| ray(cx + ox, cy + oy))
                    .map(|n| angle_between(d, n))
                    .fold(0.0, f64::max);
                let off = angle_between(d, axis);
                let (i, what) = (y * w + x, format!("{} pixel {x},{y}", kind.name()));
                if off < half - 1.5 * spread {
                    // The textbook hit (d is unit, so its length is t). A pixel its edge or
                    // a steep slope makes supersampled keeps the nearest distance over its
                    // disc (one pixel round).
                    let t_of = |d: DVec3| sphere_hit(d, centre, radius).map(|p| p.length());
                    let t = t_of(d).expect("a ray inside the silhouette hits");
                    let nearest = (0..32)
                        .filter_map(|k| {
                            let a = k as f64 * std::f64::consts::TAU / 32.0;
                            ray(cx + a.cos(), cy + a.sin())
                        })
                        .filter_map(t_of)
                        .fold(t, f64::min);
                    assert_eq!(layers.alpha[i], 1.0, "{what}: inside");
                    let z = layers.depth[i] as f64;
                    assert!(
                        z <= t * (1.0 + 1e-5) && z >= nearest - 0.02 * (t - nearest) - 1e-5 * t,
                        "{what}: depth {z} for {t} (nearest in the disc {nearest})"
                    );
                    inside += 1;
                } else if off > half + 1.5 * spread {
                    assert_eq!(layers.alpha[i], 0.0, "{what}: outside");
                    outside += 1;
                }
            }
        }
        assert!(
            inside >= 4 && outside >= 100,
            "{}: {inside} in, {outside} out",
            kind.name()
        );
    }
}

/// Angle between unit `a` and `b`, robust near 0 and pi.
fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

#[test]
fn tiles_cull_no_object_the_view_sees() {
    // Spheres all round the camera (ahead, at the frame's edges, behind, across tile borders),
    // seen through a pinhole and through a 220-degree fisheye whose rim crosses tiles. A pixel
    // whose centre ray passes well inside a sphere's silhouette (by the textbook angle, three
    // pixels' worth) and near no other is covered, at the sphere's distance (or, supersampled, a little nearer);
    // one that passes well clear of every sphere is empty.
    let (sampler, diffuse) = prepared(|_| Vec3::ONE, 32);
    let mut rng = worldproj::math::Rng(7);
    let mut spheres = vec![];
    for _ in 0..40 {
        let d = DVec3::new(
            rng.next_f64() * 2.0 - 1.0,
            rng.next_f64() * 2.0 - 1.0,
            rng.next_f64() * 2.0 - 1.0,
        )
        .normalize();
        spheres.push((d * (2.5 + 5.5 * rng.next_f64()), 0.3 + 0.7 * rng.next_f64()));
    }
    let objects: Vec<SceneObject> = spheres
        .iter()
        .map(|&(c, r)| {
            object(
                Shape::Sphere { radius: r },
                env_material(0.5, 0.0, 0.0),
                c,
                DQuat::IDENTITY,
            )
        })
        .collect();
    let turn = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::YXZ, 0.4, -0.2, 0.1));
    let fisheye = LensOptions {
        fov: Some(220.0),
        ..LensOptions::default()
    };
    let views = [
        (perspective(100.0, 160, 90, turn), 160, 90, 100f64),
        (
            View::new(ProjectionKind::Fisheye.flat(&fisheye, 1.0).unwrap(), turn),
            160,
            160,
            220.0,
        ),
    ];
    for (view, w, h, fov) in views {
        let layers = render(&objects, &sampler, &diffuse, view, w, h);
        let margin = 3.0 * (fov / w.min(h) as f64).to_radians();
        let (mut covered, mut clear) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
                let Some(d) = view.dir_from_uv(uv) else {
                    continue;
                };
                let i = y * w + x;
                let (mut nearest, mut radius) = (f64::INFINITY, 0.0);
                let mut deep = false;
                let mut near = 0;
                for &(c, r) in &spheres {
                    let inside = (r / c.length()).asin() - angle_between(d, c.normalize());
                    if inside > -margin {
                        near += 1;
                    }
                    if let Some(p) = sphere_hit(d, c, r) {
                        if p.length() < nearest {
                            (nearest, radius) = (p.length(), r);
                            deep = inside > margin;
                        }
                    }
                }
                if deep && near == 1 {
                    assert_eq!(layers.alpha[i], 1.0, "pixel {x},{y} of a {fov} lens");
                    // The centre's distance, or (a supersampled pixel) the nearest of its
                    // samples': on the same sphere, not beyond the centre's.
                    let z = layers.depth[i] as f64;
                    assert!(
                        z <= nearest * (1.0 + 1e-6) && z > nearest - radius,
                        "pixel {x},{y}: depth {z} vs {nearest}"
                    );
                    covered += 1;
                } else if near == 0 {
                    assert_eq!(layers.alpha[i], 0.0, "pixel {x},{y} of a {fov} lens");
                    clear += 1;
                }
            }
        }
        assert!(
            covered > 200 && clear > 200,
            "{fov}: {covered} covered, {clear} clear"
        );
    }
}

#[test]
fn reflections_are_blurred_over_the_shutter() {
    // A mirror ball while the camera pans 6 degrees during the shutter. Away from the ball's
    // rim each pixel sees the ball all through the exposure, and its value is the world in
    // the reflected direction averaged over the exposure: here by 64 exact reflections at
    // evenly spread times, through the same view. The still frame differs from that average
    // by far more than the renderer does.
    let f = |d: DVec3| {
        Vec3::new(
            1.0 + 0.8 * d.x as f32,
            1.0 + 0.5 * d.y as f32,
            1.0 - 0.6 * d.z as f32,
        )
    };
    let (sampler, diffuse) = prepared(f, 256);
    let env = Environment::new(&sampler, &diffuse);
    let (w, h) = (64, 64);
    let c = DVec3::new(0.0, 0.0, -4.0);
    let ball = object(
        Shape::Sphere { radius: 1.0 },
        env_material(0.0, 1.0, 0.0),
        c,
        DQuat::IDENTITY,
    );
    let pan = 6f64.to_radians();
    let view_at = |t: f64| perspective(40.0, w, h, DMat3::from_rotation_y(pan * (t - 1.0)));
    let cam = |t: f64| {
        Ok(FrameCamera {
            view: view_at(t),
            eye: DVec3::ZERO,
        })
    };
    let shutter = worldproj::pipeline::motion::Shutter {
        open: -0.5,
        close: 0.5,
        curve: worldproj::pipeline::motion::ShutterCurve::Box,
    };
    let opts = ObjectOptions::default();
    let blurred = render_objects(
        std::slice::from_ref(&ball),
        &env,
        &cam,
        1.0,
        Some(&shutter),
        w,
        h,
        None,
        &opts,
    )
    .unwrap();
    let still = render_objects(
        std::slice::from_ref(&ball),
        &env,
        &cam,
        1.0,
        None,
        w,
        h,
        None,
        &opts,
    )
    .unwrap();
    let (mut err, mut moved, mut n) = (0.0f64, 0.0f64, 0);
    for y in 0..h {
        for x in 0..w {
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            // The exact average over the exposure; skip pixels near the rim at any time.
            let mut sum = DVec3::ZERO;
            let mut inside = true;
            for k in 0..64 {
                let t = 1.0 + shutter.open + shutter.length() * (k as f64 + 0.5) / 64.0;
                let d = view_at(t).dir_from_uv(uv).unwrap();
                let Some(p) = sphere_hit(d, c, 1.0) else {
                    inside = false;
                    break;
                };
                let nrm = (p - c).normalize();
                inside &= nrm.dot(-d) > 0.5;
                sum += f(d - nrm * (2.0 * d.dot(nrm))).as_dvec3();
            }
            if !inside {
                continue;
            }
            let want = sum / 64.0;
            let i = y * w + x;
            assert_eq!(blurred.alpha[i], 1.0, "pixel {x},{y}");
            err = err.max((blurred.colour[i].as_dvec3() - want).abs().max_element());
            moved = moved.max((still.colour[i].as_dvec3() - want).abs().max_element());
            n += 1;
        }
    }
    assert!(n > 300, "{n} pixels inside all through the exposure");
    assert!(
        err < 0.01 && moved > 10.0 * err,
        "blurred within {err} of the exposure's average; the still frame {moved}"
    );
}

#[test]
fn moving_objects_match_the_brute_force_reference() {
    // A mirror ball crossing the view and a matte ball nearer, while the camera pans, with a
    // 180-degree shutter: the renderer (paths followed over the exposure, swept lookups,
    // adaptive supersampling) against `objects_reference` (every sample at its own time, its
    // own poses, shaded at that point by the materials' definitions in
    // `validation::materials`: the world in the exact mirror direction, D summed from the
    // world's texels; none of the renderer's shading code). The still frame is far from both,
    // so the test sees whether the motion is rendered at all; the still frame against a still
    // reference judges the shading alone, and a matte ball 5% too bright fails that bound.
    use worldproj::pipeline::motion::{Shutter, ShutterCurve};
    use worldproj::validation::objects::{level_error, objects_reference};
    let f = |d: DVec3| {
        let lon = d.x.atan2(-d.z);
        Vec3::new(
            1.0 + 0.8 * d.x as f32 + 0.3 * (6.0 * lon).sin() as f32,
            1.0 + 0.5 * d.y as f32,
            1.0 - 0.6 * d.z as f32 + 0.2 * (9.0 * d.y).cos() as f32,
        )
    };
    let (sampler, diffuse) = prepared(f, 128);
    let env = Environment::new(&sampler, &diffuse);
    let (w, h) = (64, 48);
    let key = |frame: f64, x: f64, z: f64| ObjectKey {
        frame,
        position: DVec3::new(x, 0.0, z),
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };
    let mut mirror = object(
        Shape::Sphere { radius: 0.8 },
        env_material(0.0, 1.0, 0.0),
        DVec3::ZERO,
        DQuat::IDENTITY,
    );
    mirror.path = ObjectPath::new(&[key(0.0, -0.8, -5.0), key(2.0, 0.8, -5.0)]);
    let matte = object(
        Shape::Sphere { radius: 0.5 },
        env_material(0.8, 0.0, 0.0),
        DVec3::new(1.0, -0.4, -3.5),
        DQuat::IDENTITY,
    );
    let objects = [mirror, matte];
    let pan = 5f64.to_radians();
    let cam = |t: f64| {
        Ok(FrameCamera {
            view: perspective(50.0, w, h, DMat3::from_rotation_y(pan * (t - 1.0))),
            eye: DVec3::ZERO,
        })
    };
    let shutter = Shutter::centred(180.0, ShutterCurve::Box);
    let opts = ObjectOptions::default();
    let ours =
        render_objects(&objects, &env, &cam, 1.0, Some(&shutter), w, h, None, &opts).unwrap();
    let still = render_objects(&objects, &env, &cam, 1.0, None, w, h, None, &opts).unwrap();
    let reference = objects_reference(
        &objects,
        &env,
        &cam,
        1.0,
        Some(&shutter),
        w,
        h,
        16,
        opts.light_paths,
    )
    .unwrap();
    assert_finite(&ours);
    let judge = |l: &ObjectLayers| {
        let e = level_error(&l.colour, &l.alpha, &reference);
        (e.psnr, e.alpha_mae)
    };
    let (psnr, alpha) = judge(&ours);
    let (psnr_still, alpha_still) = judge(&still);
    // On this code the test sees 33.6 dB and 0.029 moving, 21.1 dB and 0.147 still (its
    // failure message prints them).
    let figures = format!(
        "moving {psnr:.2} dB, alpha {alpha:.4}; still {psnr_still:.2} dB, {alpha_still:.4}"
    );
    assert!(psnr >= 30.0 && psnr >= psnr_still + 8.0, "{figures}");
    assert!(alpha <= 0.05 && alpha < 0.5 * alpha_still, "{figures}");
    // Still, over the pixels every sample covers: on this code 53.4 dB (a root-mean-square
    // difference of 0.002 after Reinhard, the reference's noise and D's interpolation). A
    // shading error of a few percent is 0.01 there (40 dB): the bound, 45 dB, lies between.
    let still_ref =
        objects_reference(&objects, &env, &cam, 1.0, None, w, h, 16, opts.light_paths).unwrap();
    let shading = |l: &ObjectLayers| level_error(&l.colour, &l.alpha, &still_ref).interior_psnr;
    let still_psnr = shading(&still);
    let mut brighter = objects.clone();
    brighter[1].material = env_material(0.84, 0.0, 0.0);
    let wrong = render_objects(&brighter, &env, &cam, 1.0, None, w, h, None, &opts).unwrap();
    let wrong_psnr = shading(&wrong);
    assert!(
        still_psnr >= 45.0 && wrong_psnr < 45.0,
        "still frame against the still reference {still_psnr:.2} dB; with D 5% too bright \
         {wrong_psnr:.2} dB"
    );
}

fn glass(ior: f64, mode: GlassMode) -> Material {
    Material::Glass {
        ior,
        tint: Vec3::ONE,
        mode,
    }
}

/// A world that changes smoothly in every direction: filtered over a small footprint it is
/// its value at the footprint's centre, to well under the tolerances here.
fn smooth_world(d: DVec3) -> Vec3 {
    Vec3::new(
        1.0 + 0.5 * d.x as f32,
        1.0 + 0.4 * d.y as f32,
        1.2 - 0.3 * d.z as f32,
    )
}

#[test]
fn a_traced_glass_sphere_shows_the_world_along_descartes_rays() {
    // The reference turns each pixel's ray by the sphere's symmetry (every inner chord at
    // the refraction angle), not by tracing it.
    let (sampler, diffuse) = prepared(smooth_world, 256);
    let (w, h) = (80, 80);
    let view = perspective(30.0, w, h, DMat3::IDENTITY);
    let c = DVec3::new(0.2, -0.1, -5.0);
    let ior = 1.5;
    let max_error = |mode: GlassMode| {
        let objects = vec![object(
            Shape::Sphere { radius: 1.0 },
            glass(ior, mode),
            c,
            DQuat::IDENTITY,
        )];
        let layers = render(&objects, &sampler, &diffuse, view, w, h);
        let mut worst = 0.0f32;
        let checked = interior_pixels(view, (w, h), c, &layers, |_, _, d, n, got| {
            let want = glass_sphere_radiance(d, n, ior, Vec3::ONE, MAX_INTERNAL_BOUNCES, &|r| {
                smooth_world(r)
            });
            worst = worst.max((got - want).abs().max_element());
        });
        assert!(checked > 1000, "{checked} interior pixels checked");
        worst
    };
    let traced = max_error(GlassMode::Traced);
    assert!(traced < 5e-3, "traced: {traced}");
    // One refraction is the paper's impression of glass, not the sphere's image.
    let bent = max_error(GlassMode::Bent);
    assert!(bent > 0.05, "bent: {bent}");
}

/// A box of half-extents `half` with one normal per face (its corners split per face), a
/// closed surface.
fn faceted_box(half: Vec3) -> TriMesh {
    let mut m = TriMesh::default();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = m.positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = Vec3::ZERO;
                p[axis] = sign * half[axis];
                p[u] = a * half[u];
                p[v] = b * half[v];
                m.positions.push(p);
                m.normals.push(n);
            }
            let quad = if sign > 0.0 {
                [0, 1, 2, 3]
            } else {
                [0, 3, 2, 1]
            };
            m.triangles
                .push([quad[0], quad[1], quad[2]].map(|i| base + i));
            m.triangles
                .push([quad[0], quad[2], quad[3]].map(|i| base + i));
        }
    }
    m
}

#[test]
fn a_glass_slab_shifts_the_view_but_does_not_bend_it() {
    let slab = faceted_box(Vec3::new(3.0, 3.0, 0.1));
    assert_eq!(slab.open_edges(), 0);
    let inst = Instance::new(
        Shape::Mesh(Arc::new(MeshShape::new(slab))),
        0,
        &Placement {
            position: DVec3::new(0.0, 0.0, -4.0),
            ..Placement::IDENTITY
        },
    );
    for d in [
        DVec3::new(0.0, 0.0, -1.0),
        DVec3::new(0.3, -0.2, -1.0).normalize(),
        DVec3::new(-0.5, 0.1, -0.8).normalize(),
    ] {
        let ray = RayCone::pinhole(
            d,
            d.any_orthonormal_vector() * 1e-3,
            d.cross(d.any_orthonormal_vector()) * 1e-3,
        );
        let hit = inst.intersect(DVec3::ZERO, d, f64::INFINITY).unwrap();
        let mut out = worldproj::shading::glass::Lookups::default();
        glass_lookups(
            &hit,
            &ray,
            &inst,
            1.5,
            Vec3::ONE,
            GlassMode::Traced,
            2e-3,
            &mut out,
        );
        // The reflection, then the exits after 0, 1, 2, ... inner reflections: forward
        // after an even number, back along the mirror direction after an odd one.
        assert!(out.len() >= 3, "{d}: {} lookups", out.len());
        let mirror = d - DVec3::Z * (2.0 * d.z);
        for (k, l) in out.iter().enumerate().skip(1) {
            let want = if k % 2 == 1 { d } else { mirror };
            assert!(
                (l.fp().dir - want).length() < 1e-9,
                "{d} exit {k}: {}",
                l.fp().dir
            );
        }
        // Nor does it magnify: the forward exit's footprint is the ray's own.
        let fp = out[1].fp();
        assert!((fp.dx - ray.dx).length() < 1e-9 && (fp.dy - ray.dy).length() < 1e-9);
        // Fresnel at both faces: the straight-through share is (1 - R)^2 of the light.
        let r = worldproj::shading::fresnel::fresnel_dielectric(-d.z, 1.5).reflected;
        assert!((out[0].weight.x as f64 - r).abs() < 1e-6);
        assert!((out[1].weight.x as f64 - (1.0 - r) * (1.0 - r)).abs() < 1e-6);
    }
}

#[test]
fn glass_of_index_one_is_invisible() {
    // No reflection and no bend. Under a constant world nothing may be lost or added: the
    // composite is the background to float rounding, silhouettes included. Under a smooth
    // world the directions must be the background's: a bend of one degree would move a
    // pixel by 0.5 x 0.017; what is allowed is the objects level's own sampling of a pixel
    // that is supersampled (its jittered samples' mean offset, and at a silhouette the
    // covered part's mean), a fraction of the world's change over a pixel (0.5 x 0.011).
    let (w, h) = (96, 64);
    let view = perspective(60.0, w, h, DMat3::from_rotation_x(-0.05));
    let check = |world: fn(DVec3) -> Vec3, tol: f32| {
        let (sampler, diffuse) = prepared(world, 256);
        let bg = worldproj::filter::render_flat_with(&sampler, &view, w, h).unwrap();
        for mode in [GlassMode::Traced, GlassMode::Bent] {
            let layers = render(
                &three_shapes(&glass(1.0, mode)),
                &sampler,
                &diffuse,
                view,
                w,
                h,
            );
            assert!(layers.alpha.iter().filter(|&&a| a == 1.0).count() > 1000);
            let out = composite(&bg, &layers);
            let worst = (0..w * h)
                .map(|i| {
                    (out.pixels[i] - bg.pixels[i]).abs().max_element() / bg.pixels[i].max_element()
                })
                .fold(0.0f32, f32::max);
            assert!(worst < tol, "{mode:?}: {worst} (tolerance {tol})");
        }
    };
    check(|_| Vec3::new(0.7, 1.3, 2.1), 1e-6);
    check(smooth_world, 3e-3);
}

#[test]
fn glass_stays_finite_at_grazing_hits_inside_out_normals_and_degenerate_triangles() {
    let (sampler, diffuse) = prepared(smooth_world, 64);
    let view = perspective(60.0, 96, 64, DMat3::from_rotation_x(-0.05));
    for mode in [GlassMode::Traced, GlassMode::Bent] {
        for ior in [1.0, 1.5, 4.0] {
            let layers = render(
                &three_shapes(&glass(ior, mode)),
                &sampler,
                &diffuse,
                view,
                96,
                64,
            );
            assert_finite(&layers);
            assert!(layers.colour.iter().all(|c| c.min_element() >= 0.0));
        }
    }
}

#[test]
fn traced_glass_refuses_an_open_mesh_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("sheet.obj");
    std::fs::write(&model, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
    for (mode, ok) in [("traced", false), ("bent", true)] {
        let text = shot_with_objects(&format!(
            r#"        (name: "pane", shape: Mesh(path: "{}"), material: Glass(mode: {mode}), keys: [(frame: 1)]),"#,
            model.display()
        ));
        let shot_path = dir.path().join("t.ron");
        std::fs::write(&shot_path, &text).unwrap();
        let shot = Shot::load(&shot_path).unwrap();
        match worldproj::scheduler::load_objects(&shot) {
            Ok(_) => assert!(ok, "an open mesh was accepted as traced glass"),
            Err(e) => {
                let e = e.to_string();
                assert!(!ok, "{e}");
                assert!(e.contains("\"pane\"") && e.contains("4 open edges"), "{e}");
                assert!(e.starts_with(&format!("{}:9:", shot_path.display())), "{e}");
            }
        }
    }
    // The shipped gem, and assimp's box, are closed.
    for name in ["gem.obj", "box.obj"] {
        let m = worldproj::io::model::load_model(&common::repo().join("assets/models").join(name))
            .unwrap();
        assert_eq!(m.open_edges(), 0, "{name}");
    }
}

#[test]
fn glass_and_lights_parse_and_bad_lights_are_placed() {
    let dir = common::repo().join("shots");
    let with_lights = |lights: &str| {
        shot_with_objects(
            r#"        (name: "g", shape: Sphere(radius: 1.0), material: Glass(ior: 1.33, tint: (0.9, 1.0, 0.9), mode: bent), keys: [(frame: 1)]),"#,
        )
        .replace("\n)", &format!("\n    lights: [{lights}],\n)"))
    };
    let shot = Shot::parse(
        &dir.join("t.ron"),
        &with_lights(
            "Point(position: (1.0, 2.0, 3.0), colour: (1.0, 0.9, 0.8), intensity: 50.0), \
             Directional(direction: (0.0, -2.0, 0.0), intensity: 3.0)",
        ),
    )
    .unwrap();
    assert_eq!(
        shot.objects[0].material,
        Material::Glass {
            ior: 1.33,
            tint: Vec3::new(0.9, 1.0, 0.9),
            mode: GlassMode::Bent
        }
    );
    assert_eq!(
        shot.lights,
        vec![
            Light::Point {
                position: DVec3::new(1.0, 2.0, 3.0),
                colour: Vec3::new(1.0, 0.9, 0.8),
                intensity: 50.0
            },
            Light::Directional {
                direction: DVec3::NEG_Y,
                colour: Vec3::ONE,
                intensity: 3.0
            },
        ]
    );
    for (lights, want) in [
        (
            "Point(position: (0.0, 0.0, 0.0), intensity: 1.0), Directional(direction: (0.0, 0.0, 0.0), intensity: 1.0)",
            "light 2: a directional light's direction must not be zero",
        ),
        (
            "Point(position: (0.0, 0.0, 0.0), intensity: -1.0)",
            "light 1: intensity must be from 0 to 1e9",
        ),
        (
            "Point(position: (0.0, 0.0, 0.0), intensity: 1e38)",
            "light 1: intensity must be from 0 to 1e9",
        ),
        (
            "Point(position: (0.0, 0.0, 0.0), colour: (1.0, -1.0, 0.0), intensity: 1.0)",
            "must be from 0 to 1e9 per channel",
        ),
        ("Spot(position: (0.0, 0.0, 0.0), intensity: 1.0)", "Spot"),
    ] {
        let text = with_lights(lights);
        let msg = match Shot::parse(&dir.join("t.ron"), &text) {
            Ok(_) => panic!("accepted: {lights}"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains(want), "{lights}\n -> {msg}");
        let line: usize = msg.split(':').nth(1).unwrap().trim().parse().unwrap_or(0);
        assert_eq!(line, text.lines().count() - 1, "{msg}: the lights' line");
    }
}

#[test]
fn highlights_are_the_lobe_averaged_over_each_pixel() {
    // A black chrome sphere lit by one sun: every pixel's highlight against the unfiltered
    // lobe supersampled over the pixel filter with textbook hits, for a highlight half a
    // pixel wide on a sphere of 72 pixels and one a tenth of a pixel wide on a sphere of 11
    // (where half its pixels are silhouettes, supersampled). Unfiltered, the speck would be
    // all or nothing at a pixel's centre.
    let (sampler, diffuse) = prepared(|_| Vec3::ZERO, 32);
    let sun = DVec3::new(-0.4, -0.5, -0.6).normalize();
    let lights = [Light::Directional {
        direction: sun,
        colour: Vec3::ONE,
        intensity: 10.0,
    }];
    let env = Environment::new(&sampler, &diffuse).with_lights(&lights);
    let table = ChromeTable::new(&[(0.0, Vec3::ZERO)]).unwrap();
    let material = Material::Chrome {
        table: Arc::new(table),
        highlights: true,
    };
    let c = DVec3::new(0.0, 0.0, -5.0);
    let l = -sun;
    for (w, fov) in [(96, 30.0), (32, 60.0)] {
        let view = perspective(fov, w, w, DMat3::IDENTITY);
        let objects = vec![object(
            Shape::Sphere { radius: 1.0 },
            material.clone(),
            c,
            DQuat::IDENTITY,
        )];
        let cam = move |_t: f64| {
            Ok(FrameCamera {
                view,
                eye: DVec3::ZERO,
            })
        };
        let layers = render_objects(
            &objects,
            &env,
            &cam,
            1.0,
            None,
            w,
            w,
            None,
            &ObjectOptions::default(),
        )
        .unwrap();
        let sphere = RefSphere {
            centre: c,
            radius: 1.0,
        };
        let width = worldproj::shading::light::HIGHLIGHT_WIDTH;
        // Blinn's lobe: twice the angle from the normal to the half-vector.
        let reference = sphere_reference(&view, DVec3::ZERO, w, w, 48, sphere, &|d, n| {
            let hv = (l - d).normalize();
            let th = 2.0 * n.cross(hv).length().atan2(n.dot(hv));
            Vec3::splat((10.0 * (-th * th / (2.0 * width * width)).exp()) as f32)
        });
        let (mut diff, mut total, mut got_sum) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..w * w {
            let (a, b) = (layers.colour[i].x as f64, reference.colour[i].x as f64);
            diff += (a - b).abs();
            total += b;
            got_sum += a;
        }
        assert!(total > 0.0);
        assert!(
            (got_sum / total - 1.0).abs() < 0.06,
            "{w}: energy {got_sum} vs {total}"
        );
        assert!(diff / total < 0.1, "{w}: L1 {}", diff / total);
    }
}
