//! Running a [`Graph`] whose world changes: wave by wave, the key worlds a wave needs are
//! made (read from the cache when there, rendered and stored when not) and their diffuse
//! maps computed, in parallel across keys; then the wave's frames render in parallel; then
//! what no later wave reads is let go.

use std::collections::{BTreeSet, HashMap};
use std::time::Instant;

use rayon::prelude::*;

use super::cache::Cache;
use super::graph::{Graph, TaskKind};
use super::job::{Frame, Job};
use super::{Output, Progress, RenderOptions, TaskCounts};
use crate::error::Result;
use crate::filter::Sampler;
use crate::shading::diffuse::DiffuseMap;
use crate::shading::diffuse_keys::DiffuseBlend;

/// What one key task produced.
struct Made {
    key: i64,
    sampler: Option<Sampler>,
    diffuse: Option<DiffuseMap>,
    from_cache: bool,
}

/// Runs `graph` for `todo` (frames in the graph's order), writing each frame with `write`.
pub(super) fn run_waves(
    job: &Job,
    graph: &Graph,
    todo: &[Output],
    opts: &RenderOptions,
    cache: Option<&Cache>,
    progress: &dyn Progress,
    write: &(dyn Fn(&Output, Frame, f64) -> Result<()> + Sync),
) -> Result<TaskCounts> {
    let mut counts = TaskCounts::default();
    let read_as_world: BTreeSet<i64> = graph
        .tasks
        .iter()
        .filter(|t| t.kind == TaskKind::Frame)
        .map(|t| graph.keys.world_of(t.frame))
        .collect();
    let size = job.world_size();
    let mut worlds: HashMap<i64, Sampler> = HashMap::new();
    let mut maps: HashMap<i64, DiffuseMap> = HashMap::new();
    for wave in graph.waves() {
        if opts.stop.requested().is_some() {
            break;
        }
        let made = wave
            .make_worlds
            .par_iter()
            .map(|&k| -> Result<Made> {
                let t0 = Instant::now();
                let key = job.world_key(k);
                let cached = match (cache, &key) {
                    (Some(c), Some(key)) => c.get(key, size),
                    _ => None,
                };
                let from_cache = cached.is_some();
                let cube = match cached {
                    Some(cube) => cube,
                    None => {
                        let cube = job.make_world(k)?;
                        if let (Some(c), Some(key)) = (cache, &key) {
                            c.put(key, &cube)?;
                        }
                        cube
                    }
                };
                progress.task_done(TaskKind::World, k, t0.elapsed().as_secs_f64());
                let diffuse = wave.make_diffuse.contains(&k).then(|| {
                    let t0 = Instant::now();
                    let map = Job::diffuse_of(&cube);
                    progress.task_done(TaskKind::Diffuse, k, t0.elapsed().as_secs_f64());
                    map
                });
                let sampler = if read_as_world.contains(&k) {
                    Some(job.prepare(cube, false)?.sampler)
                } else {
                    None
                };
                Ok(Made {
                    key: k,
                    sampler,
                    diffuse,
                    from_cache,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        for m in made {
            if m.from_cache {
                counts.worlds_cached += 1;
            } else {
                counts.worlds_made += 1;
            }
            if let Some(s) = m.sampler {
                worlds.insert(m.key, s);
            }
            if let Some(d) = m.diffuse {
                counts.diffuse_made += 1;
                maps.insert(m.key, d);
            }
        }
        let frames: Vec<&Output> = todo
            .iter()
            .filter(|o| wave.frames.contains(&o.frame))
            .collect();
        frames.par_iter().try_for_each(|o| -> Result<()> {
            if opts.stop.requested().is_some() {
                return Ok(());
            }
            let t0 = Instant::now();
            let sampler = &worlds[&graph.keys.world_of(o.frame)];
            let blend = DiffuseBlend::weighted(
                graph
                    .keys
                    .diffuse_of(o.frame)
                    .into_iter()
                    .map(|(k, w)| (&maps[&k], w)),
            );
            let frame = job.render_frame_in(o.frame, !opts.no_motion_blur, sampler, blend)?;
            write(o, frame, t0.elapsed().as_secs_f64())
        })?;
        counts.frames += frames.len();
        for k in &wave.drop_worlds {
            worlds.remove(k);
        }
        for k in &wave.drop_diffuse {
            maps.remove(k);
        }
    }
    Ok(counts)
}
