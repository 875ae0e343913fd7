//! What a job reads: the shot's models, and its world from files (planned: only what the
//! frames read), whole or frame by frame for a sequence.

use rayon::prelude::*;

use super::{sample_times, view_at, Job, KeyWorld, Worlds, DIFFUSE_EDGE};
use crate::error::{Error, Result};
use crate::filter::{pyramid_edge, BuildOptions, FilterOptions, Sampler};
use crate::io::prepared::{prepared_face, ReadStats, TILE};
use crate::io::shot::{ObjectSpec, ShapeSpec, Shot, WorldSpec};
use crate::io::spec::{load_world_part, NanPolicy, Part};
use crate::math::geom::FaceSet;
use crate::pipeline::camera::CameraPath;
use crate::pipeline::objects::{ObjectPath, SceneObject};
use crate::pipeline::plan::{faces_read_strided, finest_level, tiles_read, Probe, PLAN_STRIDE};
use crate::scene::{MeshShape, Shape};
use crate::shading::diffuse::{DiffuseMap, DiffuseMethod};
use crate::shading::{GlassMode, Material};
use crate::world::cubemap::CubeMap;
use crate::world::{BelowHorizon, World};

/// Reads each distinct model file of `shot` once and places its objects; errors point at
/// the model's path in the shot file.
pub fn load_objects(shot: &Shot) -> Result<Vec<SceneObject>> {
    load_objects_of(shot, &shot.objects)
}

/// [`load_objects`] of a list of `shot`'s objects (its own, or a Scene world's).
pub(super) fn load_objects_of(shot: &Shot, specs: &[ObjectSpec]) -> Result<Vec<SceneObject>> {
    let mut meshes: Vec<(std::path::PathBuf, std::sync::Arc<MeshShape>)> = vec![];
    let mut out = Vec::with_capacity(specs.len());
    for o in specs {
        let shape = match &o.shape {
            ShapeSpec::Sphere { radius } => Shape::Sphere { radius: *radius },
            ShapeSpec::Plane { size } => Shape::Plane { size: *size },
            ShapeSpec::Mesh { path, place } => {
                let known = meshes
                    .iter()
                    .find(|(p, _)| p == path)
                    .map(|(_, m)| m.clone());
                let mesh = match known {
                    Some(m) => m,
                    None => {
                        let mesh = crate::io::model::load_model(path).map_err(|e| Error::Shot {
                            path: shot.path.clone(),
                            line: place.0,
                            col: place.1,
                            msg: format!("object {:?}: {e}", o.name),
                        })?;
                        let m = std::sync::Arc::new(MeshShape::new(mesh));
                        meshes.push((path.clone(), m.clone()));
                        m
                    }
                };
                // Traced glass follows rays out through the far side: an open mesh has none
                // there, so it is refused rather than drawn wrong.
                if let Material::Glass {
                    mode: GlassMode::Traced,
                    ..
                } = o.material
                {
                    let open = mesh.mesh.open_edges();
                    if open > 0 {
                        return Err(Error::Shot {
                            path: shot.path.clone(),
                            line: place.0,
                            col: place.1,
                            msg: format!(
                                "object {:?}: traced glass needs a closed mesh, and this one has \
                                 {open} open edges (edges not shared by exactly two triangles); \
                                 close it, or use mode: bent",
                                o.name
                            ),
                        });
                    }
                }
                Shape::Mesh(mesh)
            }
        };
        out.push(SceneObject {
            name: o.name.clone(),
            shape,
            material: o.material.clone(),
            path: ObjectPath::new(&o.keys),
        });
    }
    Ok(out)
}

/// A file or sky world, loaded (a prepared world only in `part` when given).
pub(super) fn load_world(
    spec: &WorldSpec,
    part: Option<Part>,
) -> Result<(World, Option<ReadStats>)> {
    Ok(match spec {
        WorldSpec::Sky(sky) => {
            let sky = *sky;
            (
                World::Function(std::sync::Arc::new(move |d| sky.radiance(d))),
                None,
            )
        }
        WorldSpec::File(src) => load_world_part(
            src,
            &|p, img| NanPolicy::Refuse.apply(p, img).map(drop),
            part,
        )?,
        WorldSpec::Scene(_) => {
            return Err(Error::invalid(
                "a scene's sky is a File or a Sky, not a Scene".to_string(),
            ))
        }
        WorldSpec::Sequence(src) => {
            return Err(Error::invalid(format!(
                "{}: a world sequence is loaded frame by frame",
                src.path.display()
            )))
        }
    })
}

/// Before anything renders: every file of a world sequence is as large as the first (read
/// from their headers), so a frame that does not belong is found by name; and the files of
/// the frames in `reads` (those a render reads: its frames and their diffuse keys) decode
/// whole and hold no NaN or infinity, so a bad file is refused before the first frame is
/// written, not after. Errors name the shot (file and place of its world), the frame and
/// the file.
pub(super) fn check_sequence(
    shot: &Shot,
    src: &crate::io::spec::WorldSource,
    reads: &std::collections::BTreeSet<i64>,
) -> Result<()> {
    let frame_error = |f: i64, e: Error| e.context(sequence_frame(shot, f));
    let mut first: Option<(i64, (usize, usize))> = None;
    for f in shot.first..=shot.last {
        let path = WorldSpec::frame_source(src, f).path;
        let dims = crate::io::image_file::read_dimensions(&path).map_err(|e| frame_error(f, e))?;
        match first {
            None => first = Some((f, dims)),
            Some((f0, d0)) if d0 != dims => {
                return Err(frame_error(
                    f,
                    Error::invalid(format!(
                        "{} is {}x{}, but frame {f0} is {}x{}: every frame of a sequence has \
                         one size",
                        path.display(),
                        dims.0,
                        dims.1,
                        d0.0,
                        d0.1
                    )),
                ))
            }
            Some(_) => {}
        }
    }
    // Decoded in parallel, one file a thread at a time; the first bad frame is reported.
    let reads: Vec<i64> = reads.iter().copied().collect();
    let decoded: Vec<Result<()>> = reads
        .par_iter()
        .map(|&f| {
            let spec = WorldSpec::File(WorldSpec::frame_source(src, f));
            load_world(&spec, None)
                .map(drop)
                .map_err(|e| frame_error(f, e))
        })
        .collect();
    decoded.into_iter().collect()
}

/// What an error in frame `f` of `shot`'s world sequence is said of: the shot's file and
/// the place of its world, and the frame.
pub(super) fn sequence_frame(shot: &Shot, f: i64) -> String {
    let (line, col) = shot.world_place;
    format!(
        "{}:{line}:{col}: world sequence frame {f}",
        shot.path.display()
    )
}

/// What loading a file or sky world reads of a job: the shot, the filter's tuning, the camera
/// (for planning), and whether objects reflect the world (then it is kept whole).
pub(super) struct Loader<'a> {
    pub(super) shot: &'a Shot,
    pub(super) opts: FilterOptions,
    pub(super) camera: &'a CameraPath,
    pub(super) reflected: bool,
}

impl Loader<'_> {
    /// Loads a file or sky world for `frames`: with `plan`, only the faces and levels they
    /// read (of a prepared world only the tiles), unless objects reflect it.
    pub(super) fn load_planned(
        &self,
        spec: &WorldSpec,
        frames: &[i64],
        plan: bool,
        diffuse: bool,
    ) -> Result<(KeyWorld, Option<ReadStats>)> {
        let shot = &self.shot;
        let opts = self.opts;
        let mut faces = FaceSet::ALL;
        let mut part = None;
        // Objects reflect any direction at any scale: the whole world is kept.
        let plan = plan && shot.filter.needs_pyramid() && !self.reflected;
        let views = if plan {
            sample_times(shot, frames)
                .into_iter()
                .map(|t| view_at(shot, self.camera, t))
                .collect::<Result<Vec<_>>>()?
        } else {
            vec![]
        };
        let probe = Probe {
            views: &views,
            width: shot.width,
            height: shot.height,
            stride: PLAN_STRIDE,
        };
        if plan {
            faces = faces_read_strided(&views, shot.width, shot.height, PLAN_STRIDE);
            // A prepared world is read only in part: the faces and levels the frames use.
            if let WorldSpec::File(src) = spec {
                let prepared = crate::io::layout::looks_like_six(&src.path)
                    .then(|| prepared_face(&src.path))
                    .flatten();
                if let Some(first) = prepared {
                    let (n, _) = crate::io::image_file::read_dimensions(&first)?;
                    let tiles = tiles_read(probe, n, TILE, shot.filter, &opts);
                    part = Some(Part { faces, tiles });
                }
            }
        }
        let (world, loaded) = load_world(spec, part)?;
        // The finest level the frames read, of the cube the world is (or is baked into): finer
        // ones are not built (a prepared world was read from that level already).
        let first_level = match pyramid_edge(&world, shot.bake_size) {
            Some(n) if plan => finest_level(probe, n, shot.filter, &opts),
            _ => 0,
        };
        let build = BuildOptions {
            faces,
            bake_size: shot.bake_size,
            first_level,
        };
        Ok((self.key_world(world, &build, diffuse)?, loaded))
    }

    /// A loaded world prepared for the shot's filter by `build`, with its diffuse map when
    /// `diffuse`: made from the finest level the sampler holds, or, for the point filters,
    /// from a cube baked for it.
    pub(super) fn key_world(
        &self,
        world: World,
        build: &BuildOptions,
        diffuse: bool,
    ) -> Result<KeyWorld> {
        let shot = &self.shot;
        let point_world = (diffuse && !shot.filter.needs_pyramid()).then(|| world.clone());
        let sampler = Sampler::with_build(world, shot.filter, self.opts, build)?;
        let diffuse = if !diffuse {
            None
        } else {
            Some(match (sampler.pyramid(), point_world) {
                (Some(p), _) => {
                    DiffuseMap::compute(p.base(), DiffuseMethod::default(), DIFFUSE_EDGE)
                }
                (None, Some(w)) => {
                    let n = pyramid_edge(&w, shot.bake_size).unwrap_or(256).min(1024);
                    let mip = crate::world::bake::pyramid(&w, n, FaceSet::ALL, 0);
                    DiffuseMap::compute(mip.base(), DiffuseMethod::default(), DIFFUSE_EDGE)
                }
                (None, None) => unreachable!("a point filter keeps the world"),
            })
        };
        Ok(KeyWorld { sampler, diffuse })
    }
}

/// A world made at a key (a cube), prepared for `shot`'s filter with only `faces` built, with
/// its diffuse map when `diffuse` (made from the cube itself, which is the pyramid's finest
/// level).
pub(super) fn prepare_cube(
    shot: &Shot,
    opts: FilterOptions,
    faces: FaceSet,
    cube: CubeMap,
    diffuse: bool,
) -> Result<KeyWorld> {
    let diffuse = diffuse.then(|| Job::diffuse_of(&cube));
    let build = BuildOptions {
        bake_size: shot.bake_size,
        faces,
        ..BuildOptions::default()
    };
    let world = World::Cube {
        cube,
        below: BelowHorizon::Error,
    };
    let sampler = Sampler::with_build(world, shot.filter, opts, &build)?;
    Ok(KeyWorld { sampler, diffuse })
}

impl Job {
    /// The loader of this job's file worlds.
    pub(super) fn loader(&self) -> Loader<'_> {
        Loader {
            shot: &self.shot,
            opts: self.opts,
            camera: &self.camera,
            reflected: !self.objects.is_empty(),
        }
    }

    /// Frame `k`'s world of a sequence, loaded and prepared, with its diffuse map when
    /// `diffuse`.
    pub fn load_key(&self, k: i64, diffuse: bool) -> Result<KeyWorld> {
        let Worlds::Sequence(src) = &self.worlds else {
            return Err(Error::invalid(format!(
                "{}: the world is not a sequence of files",
                self.shot.path.display()
            )));
        };
        // Frame k alone reads world k: only what it reads is built (planning is off when
        // objects reflect it).
        let spec = WorldSpec::File(WorldSpec::frame_source(src, k));
        Ok(self
            .loader()
            .load_planned(&spec, &[k], self.plan, diffuse)
            .map_err(|e| e.context(sequence_frame(&self.shot, k)))?
            .0)
    }
}
