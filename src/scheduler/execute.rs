//! Running a shot's [`Graph`], the one executor: wave by wave, the key worlds a wave needs
//! are made (read from the cache when there, rendered and stored when not) and their diffuse
//! maps computed, in parallel across keys; then the wave's frames render in parallel; then
//! what no later wave reads is let go. A world that never changes is one wave whose world
//! `Job::new` made.

use std::collections::{BTreeSet, HashMap};
use std::time::Instant;

use rayon::prelude::*;

use super::cache::Cache;
use super::graph::{Graph, TaskKind};
use super::job::{FarLevel, Frame, FrameWorld, Job, Level};
use super::{Output, Progress, RenderOptions, TaskCounts};
use crate::error::{Error, Result};
use crate::filter::Sampler;
use crate::shading::diffuse::DiffuseMap;
use crate::shading::diffuse_keys::DiffuseBlend;
use crate::world::cubemap::CubeMap;

/// What one key task produced.
struct Made {
    key: i64,
    sampler: Option<Sampler>,
    /// The far level at this key, when the shot splits its scene and the far part changes.
    far: Option<FarLevel>,
    diffuse: Option<DiffuseMap>,
    from_cache: bool,
}

/// Runs `graph` for `todo` (frames in the graph's order), writing each frame with `write`;
/// returns the tasks run and the texel memory of the largest key world made (its far level
/// included), in bytes.
pub(super) fn run_waves(
    job: &Job,
    graph: &Graph,
    todo: &[Output],
    opts: &RenderOptions,
    cache: Option<&Cache>,
    progress: &dyn Progress,
    write: &(dyn Fn(&Output, Frame, f64) -> Result<()> + Sync),
) -> Result<(TaskCounts, usize)> {
    let mut counts = TaskCounts::default();
    let mut largest = 0;
    // A world that never changes: made (with its diffuse map) by Job::new, once.
    let fixed = job.fixed_frame_world();
    if let Some(world) = job.fixed() {
        counts.worlds_made = 1;
        counts.diffuse_made = usize::from(world.diffuse.is_some());
        largest = job.world_bytes();
    }
    // Temporaries that killed renders left where this run's entries go.
    if let Some(c) = cache {
        let entries: Vec<std::path::PathBuf> = graph
            .tasks
            .iter()
            .filter(|t| t.kind == TaskKind::World)
            .flat_map(|t| [Level::Whole, Level::Far].map(|l| job.world_key(t.frame, l)))
            .flatten()
            .map(|k| c.path(&k))
            .collect();
        counts.stale_removed = crate::io::atomic::remove_stale_temporaries(&entries);
    }
    let read_as_world: BTreeSet<i64> = graph
        .tasks
        .iter()
        .filter(|t| t.kind == TaskKind::Frame)
        .map(|t| graph.keys.world_of(t.frame))
        .collect();
    let mut worlds: HashMap<i64, Sampler> = HashMap::new();
    let mut fars: HashMap<i64, FarLevel> = HashMap::new();
    let mut maps: HashMap<i64, DiffuseMap> = HashMap::new();
    for wave in graph.waves() {
        if opts.stop.requested().is_some() {
            break;
        }
        let made = wave
            .make_worlds
            .par_iter()
            .filter(|_| fixed.is_none())
            .map(|&k| {
                make_key(
                    job,
                    cache,
                    k,
                    wave.make_diffuse.contains(&k),
                    read_as_world.contains(&k),
                    progress,
                )
            })
            .collect::<Result<Vec<_>>>();
        // A stop ended a bake: no frame of this wave can render (those in flight in other
        // waves are done); the caller reports the stop.
        let made = match made {
            Err(Error::Stopped) => break,
            made => made?,
        };
        for m in made {
            largest = largest.max(
                m.sampler.as_ref().map_or(0, Sampler::bytes)
                    + m.far.as_ref().map_or(0, |f| f.sampler.bytes()),
            );
            if m.from_cache {
                counts.worlds_cached += 1;
            } else {
                counts.worlds_made += 1;
            }
            if let Some(s) = m.sampler {
                worlds.insert(m.key, s);
            }
            if let Some(s) = m.far {
                fars.insert(m.key, s);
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
            let keyed;
            let world = match &fixed {
                Some(world) => world,
                None => {
                    let k = graph.keys.world_of(o.frame);
                    keyed = FrameWorld {
                        env: &worlds[&k],
                        far: fars.get(&k).or(job.far()),
                        diffuse: DiffuseBlend::at(
                            graph
                                .keys
                                .diffuse_of(o.frame)
                                .into_iter()
                                .map(|k| (&maps[&k], k)),
                            o.frame as f64,
                            graph.keys.interp,
                        ),
                    };
                    &keyed
                }
            };
            let frame = job
                .render_frame_in(o.frame, !opts.no_motion_blur, world)
                .map_err(|e| e.context(format!("frame {}", o.frame)))?;
            write(o, frame, t0.elapsed().as_secs_f64())
        })?;
        counts.frames += frames.len();
        for k in &wave.drop_worlds {
            worlds.remove(k);
            fars.remove(k);
        }
        for k in &wave.drop_diffuse {
            maps.remove(k);
        }
    }
    Ok((counts, largest))
}

/// Makes key `k`'s world (a sequence's file, or a scene's levels from the cache or rendered),
/// with its diffuse map when `diffuse`, and prepares it for the frames when `read` (some
/// frame reads it as its world, not only its diffuse map).
fn make_key(
    job: &Job,
    cache: Option<&Cache>,
    k: i64,
    diffuse: bool,
    read: bool,
    progress: &dyn Progress,
) -> Result<Made> {
    let size = job.world_size();
    progress.task_started(TaskKind::World, k);
    let t0 = Instant::now();
    if job.is_sequence() {
        // A file per frame: loaded, not cached (it is on disk already).
        let w = job.load_key(k, diffuse)?;
        progress.task_done(TaskKind::World, k, t0.elapsed().as_secs_f64());
        if w.diffuse.is_some() {
            progress.task_done(TaskKind::Diffuse, k, 0.0);
        }
        return Ok(Made {
            key: k,
            sampler: read.then_some(w.sampler),
            far: None,
            diffuse: w.diffuse,
            from_cache: false,
        });
    }
    let (cube, from_cache) = world_at(job, cache, k, Level::Whole, size)?;
    let far = if job.far_per_key() && read {
        let (cube, _) = world_at(job, cache, k, Level::Far, size)?;
        Some(job.far_level(cube, job.near_reads_diffuse())?)
    } else {
        None
    };
    progress.task_done(TaskKind::World, k, t0.elapsed().as_secs_f64());
    let diffuse = diffuse.then(|| {
        let t0 = Instant::now();
        let map = Job::diffuse_of(&cube);
        progress.task_done(TaskKind::Diffuse, k, t0.elapsed().as_secs_f64());
        map
    });
    let sampler = if read {
        Some(job.prepare(cube, false)?.sampler)
    } else {
        None
    };
    Ok(Made {
        key: k,
        sampler,
        far,
        diffuse,
        from_cache,
    })
}

/// The world of `level` at key `k`: from the cache when an entry is there, else rendered
/// (and stored); whether it came from the cache.
fn world_at(
    job: &Job,
    cache: Option<&Cache>,
    k: i64,
    level: Level,
    size: usize,
) -> Result<(CubeMap, bool)> {
    let key = job.world_key(k, level);
    if let (Some(c), Some(key)) = (cache, &key) {
        if let Some(cube) = c.get(key, size) {
            return Ok((cube, true));
        }
    }
    let cube = job.make_world(k, level)?;
    if let (Some(c), Some(key)) = (cache, &key) {
        c.put(key, &cube)?;
    }
    Ok((cube, false))
}

/// Makes every world `graph` reads (a scene's, rendered from models) into `cache`, in
/// parallel across keys, and renders nothing; worlds already there are not made again.
pub(super) fn make_keys(
    job: &Job,
    graph: &Graph,
    cache: Option<&Cache>,
    progress: &dyn Progress,
    stop: &super::Stop,
) -> Result<TaskCounts> {
    let keys: Vec<i64> = graph
        .tasks
        .iter()
        .filter(|t| t.kind == TaskKind::World)
        .map(|t| t.frame)
        .collect();
    if job
        .world_key(keys.first().copied().unwrap_or(0), Level::Whole)
        .is_none()
    {
        // Not a world rendered from models: there is nothing to make ahead.
        return Ok(TaskCounts::default());
    }
    let size = job.world_size();
    let made = keys
        .par_iter()
        .map(|&k| -> Result<(usize, usize)> {
            // A stop starts no new key (those in flight are finished and stored).
            if stop.requested().is_some() {
                return Ok((0, 0));
            }
            progress.task_started(TaskKind::World, k);
            let t0 = Instant::now();
            let mut n = (0, 0);
            let mut levels = vec![Level::Whole];
            if job.far_per_key() {
                levels.push(Level::Far);
            }
            for level in levels {
                match world_at(job, cache, k, level, size) {
                    // Stopped within the bake: this key is not made.
                    Err(Error::Stopped) => return Ok(n),
                    Ok((_, true)) => n.1 += 1,
                    Ok((_, false)) => n.0 += 1,
                    Err(e) => return Err(e),
                }
            }
            progress.task_done(TaskKind::World, k, t0.elapsed().as_secs_f64());
            Ok(n)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(TaskCounts {
        worlds_made: made.iter().map(|m| m.0).sum(),
        worlds_cached: made.iter().map(|m| m.1).sum(),
        ..TaskCounts::default()
    })
}
