//! The shot as a graph of tasks: the world made at its key frames, a diffuse map made from
//! the world at each diffuse key, and the frames, each reading the world of its nearest key
//! and the diffuse keys around it (Greene 1986, section 7: diffuse maps made "at intervals
//! (say every tenth frame)" and interpolated between).
//!
//! [`Keys`] says when the world and the diffuse maps are made; [`Graph::new`] lists the
//! tasks a set of frames needs, and nothing else; [`Graph::waves`] orders them for running:
//! frames in order, grouped by the world they read, each group preceded by the tasks it
//! needs that earlier groups did not make, and followed by what no later group reads, so
//! each task runs once and what later frames reuse stays in memory only while they need it.
//! Planning is pure: it reads the shot, never a file.

use std::collections::BTreeSet;

use crate::io::shot::{Shot, WorldSpec};
use crate::shading::diffuse_keys::{key_frames, key_reads, KeyInterp};
use crate::shading::Material;

/// What a task makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TaskKind {
    /// The world at a key frame: loaded, or rendered from models, and prepared for lookups.
    World,
    /// The diffuse illumination map of the world at a key frame.
    Diffuse,
    /// A frame, rendered and written.
    Frame,
}

impl TaskKind {
    pub const ALL: [TaskKind; 3] = [TaskKind::World, TaskKind::Diffuse, TaskKind::Frame];

    pub fn name(self) -> &'static str {
        match self {
            TaskKind::World => "world",
            TaskKind::Diffuse => "diffuse",
            TaskKind::Frame => "frame",
        }
    }
}

/// One task: what it makes, at which frame, and the tasks it reads (indices into
/// [`Graph::tasks`], all earlier).
#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub kind: TaskKind,
    pub frame: i64,
    pub reads: Vec<usize>,
}

/// When a shot's world and its diffuse maps are made.
#[derive(Clone, Debug, PartialEq)]
pub struct Keys {
    /// Frames the world is made at, increasing; the first frame alone when it never changes.
    pub world: Vec<i64>,
    /// Whether the world changes over the shot (and so is made at each key).
    pub changes: bool,
    /// Frames a diffuse map is made at, increasing; empty when nothing reads one, the first
    /// frame alone when the world never changes.
    pub diffuse: Vec<i64>,
    pub interp: KeyInterp,
}

impl Keys {
    /// The keys of `shot`; `needs_diffuse` says whether any material reads a diffuse map.
    ///
    /// A world that never changes (a file, a sky, a scene where nothing moves) is made once.
    /// A changing scene is made every `every` frames of the world (and at the shot's ends), a
    /// world sequence at every frame; the diffuse maps every `diffuse.every` frames, or at
    /// the world's keys when the shot gives no `diffuse:`.
    pub fn of(shot: &Shot, needs_diffuse: bool) -> Keys {
        let (first, last) = (shot.first, shot.last);
        let world_every = match &shot.world {
            WorldSpec::Scene(scene) if scene.changes(shot) => Some(scene.every),
            // A file per frame: every frame is a key.
            WorldSpec::Sequence(_) => Some(1),
            _ => None,
        };
        let interp = shot.diffuse.map_or(KeyInterp::Linear, |d| d.interpolate);
        let Some(every) = world_every else {
            return Keys {
                world: vec![first],
                changes: false,
                diffuse: if needs_diffuse { vec![first] } else { vec![] },
                interp,
            };
        };
        let diffuse_every = shot.diffuse.map_or(every, |d| d.every);
        Keys {
            world: key_frames(first, last, every),
            changes: true,
            diffuse: if needs_diffuse {
                key_frames(first, last, diffuse_every)
            } else {
                vec![]
            },
            interp,
        }
    }

    /// The world key frame `frame` reads: the nearest (the earlier of two as near).
    pub fn world_of(&self, frame: i64) -> i64 {
        let i = self.world.partition_point(|&k| k <= frame);
        match (i.checked_sub(1).map(|j| self.world[j]), self.world.get(i)) {
            (Some(a), Some(&b)) if b - frame < frame - a => b,
            (Some(a), _) => a,
            (None, Some(&b)) => b,
            (None, None) => frame,
        }
    }

    /// The diffuse keys frame `frame` reads, in increasing frames
    /// ([`crate::shading::diffuse_keys::DiffuseBlend::at`] interpolates them).
    pub fn diffuse_of(&self, frame: i64) -> Vec<i64> {
        key_reads(&self.diffuse, frame as f64, self.interp)
            .into_iter()
            .map(|i| self.diffuse[i])
            .collect()
    }
}

/// Whether any of `materials` reads a diffuse map (an environment-mapped material with a
/// diffuse colour); chrome and glass do not.
pub fn materials_read_diffuse<'a>(materials: impl IntoIterator<Item = &'a Material>) -> bool {
    materials.into_iter().any(Material::reads_diffuse)
}

/// The graph of `shot`'s `frames`, from the shot file alone (nothing is read or rendered).
pub fn plan_shot(shot: &Shot, frames: &[i64]) -> Graph {
    let diffuse = materials_read_diffuse(shot.objects.iter().map(|o| &o.material));
    Graph::new(Keys::of(shot, diffuse), frames)
}

/// A task's estimated cost, in millions of pixels (or texels) rendered: a world rendered
/// from models, six faces (twice with a far level per key); a file or sky world, one bake
/// of its cube; a diffuse map, its 6 x 32^2 normals (a small fixed cost); a frame, its
/// pixels.
pub fn task_cost(shot: &Shot, task: &Task) -> f64 {
    let mpx = |n: usize| n as f64 / 1e6;
    match task.kind {
        TaskKind::World => match &shot.world {
            // With a near/far split that follows an object, each key bakes the far level too.
            WorldSpec::Scene(scene) => {
                let levels = match (&scene.far_beyond, &scene.centre) {
                    (Some(_), crate::io::shot::SceneCentre::Follow(_)) => 2,
                    _ => 1,
                };
                mpx(levels * 6 * scene.size * scene.size)
            }
            _ => mpx(6 * shot.bake_size.unwrap_or(512).pow(2)),
        },
        TaskKind::Diffuse => mpx(6 * 32 * 32),
        TaskKind::Frame => mpx(shot.width * shot.height),
    }
}

/// The tasks a set of frames needs.
#[derive(Clone, Debug, PartialEq)]
pub struct Graph {
    pub keys: Keys,
    /// Worlds, then diffuse maps, then frames, each kind by frame.
    pub tasks: Vec<Task>,
}

/// A step of running a graph: make these worlds and diffuse maps (none made before), render
/// these frames, then let go of what no later wave reads.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Wave {
    pub make_worlds: Vec<i64>,
    pub make_diffuse: Vec<i64>,
    pub frames: Vec<i64>,
    pub drop_worlds: Vec<i64>,
    pub drop_diffuse: Vec<i64>,
}

impl Graph {
    /// The tasks `frames` need under `keys`: each frame, the world key it reads, the diffuse
    /// keys it reads and the worlds those are made from; no other key.
    pub fn new(keys: Keys, frames: &[i64]) -> Graph {
        let frames: BTreeSet<i64> = frames.iter().copied().collect();
        let diffuse: BTreeSet<i64> = frames.iter().flat_map(|&f| keys.diffuse_of(f)).collect();
        let worlds: BTreeSet<i64> = frames
            .iter()
            .map(|&f| keys.world_of(f))
            .chain(diffuse.iter().copied())
            .collect();
        let mut tasks = vec![];
        let index = |tasks: &[Task], kind, frame| {
            tasks
                .iter()
                .position(|t: &Task| t.kind == kind && t.frame == frame)
                .expect("planned before its readers")
        };
        for &k in &worlds {
            tasks.push(Task {
                kind: TaskKind::World,
                frame: k,
                reads: vec![],
            });
        }
        for &k in &diffuse {
            let world = index(&tasks, TaskKind::World, k);
            tasks.push(Task {
                kind: TaskKind::Diffuse,
                frame: k,
                reads: vec![world],
            });
        }
        for &f in &frames {
            let mut reads = vec![index(&tasks, TaskKind::World, keys.world_of(f))];
            for k in keys.diffuse_of(f) {
                reads.push(index(&tasks, TaskKind::Diffuse, k));
            }
            tasks.push(Task {
                kind: TaskKind::Frame,
                frame: f,
                reads,
            });
        }
        Graph { keys, tasks }
    }

    /// How many tasks of `kind` the graph holds.
    pub fn count(&self, kind: TaskKind) -> usize {
        self.tasks.iter().filter(|t| t.kind == kind).count()
    }

    /// The tasks in running order: frames in order, grouped by the world key they read.
    pub fn waves(&self) -> Vec<Wave> {
        let frames: Vec<&Task> = self
            .tasks
            .iter()
            .filter(|t| t.kind == TaskKind::Frame)
            .collect();
        let mut waves: Vec<Wave> = vec![];
        let mut last_world = None;
        for t in &frames {
            let world = self.keys.world_of(t.frame);
            if last_world != Some(world) {
                waves.push(Wave::default());
                last_world = Some(world);
            }
            waves.last_mut().expect("pushed").frames.push(t.frame);
        }
        // What each wave reads: its frames' world and diffuse keys, and the worlds of the
        // diffuse keys it makes.
        let (mut made_worlds, mut made_diffuse) = (BTreeSet::new(), BTreeSet::new());
        let reads: Vec<(BTreeSet<i64>, BTreeSet<i64>)> = waves
            .iter_mut()
            .map(|w| {
                let diffuse: BTreeSet<i64> = w
                    .frames
                    .iter()
                    .flat_map(|&f| self.keys.diffuse_of(f))
                    .collect();
                w.make_diffuse = diffuse
                    .iter()
                    .copied()
                    .filter(|k| made_diffuse.insert(*k))
                    .collect();
                let worlds: BTreeSet<i64> = w
                    .frames
                    .iter()
                    .map(|&f| self.keys.world_of(f))
                    .chain(w.make_diffuse.iter().copied())
                    .collect();
                w.make_worlds = worlds
                    .iter()
                    .copied()
                    .filter(|k| made_worlds.insert(*k))
                    .collect();
                (worlds, diffuse)
            })
            .collect();
        for i in 0..waves.len() {
            let later_worlds: BTreeSet<i64> = reads[i + 1..]
                .iter()
                .flat_map(|r| r.0.iter().copied())
                .collect();
            let later_diffuse: BTreeSet<i64> = reads[i + 1..]
                .iter()
                .flat_map(|r| r.1.iter().copied())
                .collect();
            waves[i].drop_worlds = reads[i]
                .0
                .iter()
                .copied()
                .filter(|k| !later_worlds.contains(k))
                .collect();
            waves[i].drop_diffuse = reads[i]
                .1
                .iter()
                .copied()
                .filter(|k| !later_diffuse.contains(k))
                .collect();
        }
        waves
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys(world: Vec<i64>, diffuse: Vec<i64>, interp: KeyInterp) -> Keys {
        Keys {
            changes: world.len() > 1,
            world,
            diffuse,
            interp,
        }
    }

    #[test]
    fn a_frame_reads_the_nearest_world_key() {
        let k = keys(vec![1, 10, 20, 30], vec![], KeyInterp::Linear);
        let got: Vec<i64> = [0, 1, 5, 6, 10, 15, 16, 29, 30, 31]
            .iter()
            .map(|&f| k.world_of(f))
            .collect();
        assert_eq!(got, vec![1, 1, 1, 10, 10, 10, 20, 30, 30, 30]);
    }

    /// Every key task is made once, before any frame that reads it, and let go after the
    /// last; a frame range makes only the keys it reads.
    #[test]
    fn waves_make_each_key_once_and_only_what_frames_read() {
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            let k = keys(key_frames(1, 48, 10), key_frames(1, 48, 5), interp);
            for frames in [(1..=48).collect::<Vec<_>>(), vec![23, 24, 25], vec![48]] {
                let g = Graph::new(k.clone(), &frames);
                let waves = g.waves();
                let (mut worlds, mut diffuse) = (BTreeSet::new(), BTreeSet::new());
                let mut seen_frames = vec![];
                for w in &waves {
                    for &x in &w.make_worlds {
                        assert!(worlds.insert(x), "world {x} made twice");
                    }
                    for &x in &w.make_diffuse {
                        assert!(diffuse.insert(x), "diffuse {x} made twice");
                        assert!(worlds.contains(&x), "diffuse {x} before its world");
                    }
                    for &f in &w.frames {
                        assert!(worlds.contains(&k.world_of(f)));
                        for d in k.diffuse_of(f) {
                            assert!(diffuse.contains(&d), "frame {f} before diffuse {d}");
                        }
                        seen_frames.push(f);
                    }
                    for x in &w.drop_worlds {
                        assert!(worlds.remove(x));
                    }
                    for x in &w.drop_diffuse {
                        assert!(diffuse.remove(x));
                    }
                }
                assert_eq!(seen_frames, frames);
                assert!(
                    worlds.is_empty() && diffuse.is_empty(),
                    "all let go at the end"
                );
                // Exactly the keys the frames read (and the worlds of those diffuse keys).
                let read: BTreeSet<i64> = frames.iter().flat_map(|&f| k.diffuse_of(f)).collect();
                assert_eq!(g.count(TaskKind::Diffuse), read.len());
                let world_read: BTreeSet<i64> = frames
                    .iter()
                    .map(|&f| k.world_of(f))
                    .chain(read.iter().copied())
                    .collect();
                assert_eq!(g.count(TaskKind::World), world_read.len());
                assert_eq!(g.count(TaskKind::Frame), frames.len());
            }
        }
        // Frames 23-25 with linear keys every 5 read diffuse keys 20 and 25 (frame 25 reads
        // its own key alone), and the world of key 20 (the nearest; 25 is as near to 20 as
        // to 30); 25 is a world made only for its diffuse map.
        let k = keys(
            key_frames(1, 48, 10),
            key_frames(1, 48, 5),
            KeyInterp::Linear,
        );
        let g = Graph::new(k, &[23, 24, 25]);
        let at = |kind| {
            g.tasks
                .iter()
                .filter(|t| t.kind == kind)
                .map(|t| t.frame)
                .collect::<Vec<_>>()
        };
        assert_eq!(at(TaskKind::Diffuse), vec![20, 25]);
        assert_eq!(at(TaskKind::World), vec![20, 25]);
    }
}
