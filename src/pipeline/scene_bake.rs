//! A world rendered from models (Greene 1986, Plate 2): the scene seen from a centre point,
//! rendered into the six 90-degree faces of a cube projection by the same renderer that
//! renders a shot's near objects, each face composited over the sky seen through it.
//!
//! A face is a square perspective view of 90 degrees whose pixels are the cube's texels
//! (centres at `(i + 0.5) / size`, [`CubeFace`]'s axes), so a texel sees exactly the
//! direction the cube stores there, and the pixel filter of a texel next to an edge reaches
//! over it into the next face's directions as a lookup does: the faces join without a seam.

use glam::{DMat3, DVec2, DVec3};

use super::objects::{composite, render_objects, FrameCamera, ObjectOptions, SceneObject};
use crate::error::{Error, Result};
use crate::filter::render_flat_with;
use crate::math::geom::{CubeFace, FaceSet};
use crate::projection::{Flat, Lens, View};
use crate::shading::Environment;
use crate::shading::LightPaths;
use crate::world::cubemap::CubeMap;
use crate::world::image::check_size;

/// The view through cube face `face` from the cube's centre: view -Z along the face's
/// normal, +X along its right, -Y along its down.
pub fn face_view(face: CubeFace) -> View {
    let world_from_view = DMat3::from_cols(face.right(), -face.down(), -face.normal());
    View::new(
        Flat::Lens(Lens::perspective(
            std::f64::consts::FRAC_PI_2,
            1.0,
            DVec2::ZERO,
        )),
        world_from_view,
    )
}

/// `objects` at frame time `frame`, seen from `centre` over the sky that `env` samples
/// (which also shades them), rendered into a full cube of `size` texels a face edge, the
/// objects seeing and shadowing each other as `paths` says.
pub fn bake_scene(
    objects: &[SceneObject],
    env: &Environment,
    centre: DVec3,
    frame: f64,
    size: usize,
    paths: LightPaths,
) -> Result<CubeMap> {
    bake_scene_faces(
        objects,
        env,
        centre,
        frame,
        size,
        FaceSet::ALL,
        paths,
        &|| true,
    )
}

/// [`bake_scene`] of the faces in `faces` only; the others are left black (for a world that
/// only a camera reads, which planning showed never sees them). `keep_going` is asked before
/// each face: when it says no, the bake ends with [`Error::Stopped`], so a signal is
/// answered within a face rather than a whole cube.
#[allow(clippy::too_many_arguments)]
pub fn bake_scene_faces(
    objects: &[SceneObject],
    env: &Environment,
    centre: DVec3,
    frame: f64,
    size: usize,
    faces: FaceSet,
    paths: LightPaths,
    keep_going: &(dyn Fn() -> bool + Sync),
) -> Result<CubeMap> {
    check_size("a baked cube face", size as u64, 6 * size as u64)?;
    let mut cube = CubeMap::new(size, false);
    for face in faces.iter() {
        if !keep_going() {
            return Err(Error::Stopped);
        }
        let view = face_view(face);
        let sky = render_flat_with(env.sampler, &view, size, size)?;
        let camera_at = move |_t: f64| Ok(FrameCamera { view, eye: centre });
        let near = render_objects(
            objects,
            env,
            &camera_at,
            frame,
            None,
            size,
            size,
            None,
            &ObjectOptions {
                light_paths: paths,
                ..ObjectOptions::default()
            },
        )?;
        cube.faces[face.index()] = composite(&sky, &near);
    }
    Ok(cube)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::geom::FaceUv;
    use crate::projection::cube::dir_from_face_uv;

    /// Every texel centre of every face looks where the cube stores it.
    #[test]
    fn face_views_see_the_cube_texels_directions() {
        let n = 7;
        for face in CubeFace::ALL {
            let view = face_view(face);
            for j in 0..n {
                for i in 0..n {
                    let uv = DVec2::new((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                    let want = dir_from_face_uv(FaceUv { face, uv });
                    let got = view.dir_from_uv(uv).unwrap().normalize();
                    assert!(
                        (got - want).length() < 1e-12,
                        "{face:?} {uv}: {got} vs {want}"
                    );
                }
            }
        }
    }
}
