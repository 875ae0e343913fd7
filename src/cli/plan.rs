//! `worldproj plan`: a shot's task graph (the worlds made at key frames, the diffuse maps,
//! the frames, what each reads, and an estimate of its cost), without rendering anything.

use std::fmt::Write;
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use worldproj::io::sequence::Sequence;
use worldproj::io::shot::{SceneCentre, Shot, WorldSpec};
use worldproj::named::Named;
use worldproj::pipeline::frames::parse_frames;
use worldproj::scheduler::graph::{plan_shot, task_cost, Graph, TaskKind};

#[derive(Args)]
pub struct PlanArgs {
    /// Shot or sequence file (RON).
    shot: PathBuf,
    /// Frames to plan, e.g. `1-100`, `1-10,20-30` [default: the shot's range].
    #[arg(long)]
    frames: Option<String>,
}

pub fn run(a: PlanArgs) -> Result<()> {
    if super::sequence_without_frames(&a.shot, &a.frames)? {
        // Each shot's plan in turn, with the frames the sequence renders of it.
        let seq = Sequence::load(&a.shot)?;
        say!(
            "sequence {:?} ({}): {} shot(s)\n",
            seq.name,
            seq.path.display(),
            seq.shots.len()
        )?;
        for s in &seq.shots {
            let graph = plan_shot(&s.shot, &s.frames);
            say!("{}", describe(&s.shot, &graph))?;
        }
        return Ok(());
    }
    let shot = Shot::load(&a.shot)?;
    let frames = match &a.frames {
        Some(s) => parse_frames(s)?,
        None => (shot.first..=shot.last).collect(),
    };
    let graph = plan_shot(&shot, &frames);
    // A closed reader (`plan | head`) ends the command quietly, as `info` does.
    use std::io::Write as _;
    write!(std::io::stdout(), "{}", describe(&shot, &graph))?;
    Ok(())
}

/// The plan as text: what the world is and when it is made, then one line per task.
fn describe(shot: &Shot, graph: &Graph) -> String {
    let mut out = String::new();
    let keys = &graph.keys;
    let list = |v: &[i64]| {
        v.iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(out, "shot {:?} ({})", shot.name, shot.path.display());
    let world = match &shot.world {
        WorldSpec::Scene(s) => {
            let from = match &s.centre {
                SceneCentre::Fixed(c) => format!("from ({}, {}, {})", c.x, c.y, c.z),
                SceneCentre::Follow(name) => format!("from object {name:?}"),
            };
            let split = match s.far_beyond {
                Some(d) => format!(
                    "; objects within {d} of the centre are rendered each frame (the near \
                     level), the rest baked without them (the far level, the background)"
                ),
                None => String::new(),
            };
            if keys.changes {
                format!(
                    "rendered from {} models {from} into {}^2 faces, every {} frames{split}",
                    s.objects.len(),
                    s.size,
                    s.every
                )
            } else {
                format!(
                    "rendered from {} models {from} into {}^2 faces, once (nothing in it \
                     moves){split}",
                    s.objects.len(),
                    s.size
                )
            }
        }
        WorldSpec::File(src) => format!("the file {}, loaded once", src.path.display()),
        WorldSpec::Sky(_) => "the procedural sky, baked once".into(),
        WorldSpec::Sequence(src) => format!(
            "a file per frame, {}, each loaded for its frame",
            src.path.display()
        ),
    };
    let _ = writeln!(out, "world: {world}");
    let _ = writeln!(out, "world keys: {}", list(&keys.world));
    if keys.diffuse.is_empty() {
        let _ = writeln!(out, "diffuse keys: none (no material reads a diffuse map)");
    } else {
        let _ = writeln!(
            out,
            "diffuse keys: {} ({} between)",
            list(&keys.diffuse),
            keys.interp.name()
        );
    }
    let label = |i: usize| {
        let t = &graph.tasks[i];
        format!("{}@{}", t.kind.name(), t.frame)
    };
    let _ = writeln!(out, "\n{:<16} {:>10}  reads", "task", "cost (Mpx)");
    for (i, t) in graph.tasks.iter().enumerate() {
        let reads = t
            .reads
            .iter()
            .map(|&r| label(r))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            out,
            "{:<16} {:>10.3}  {}",
            label(i),
            task_cost(shot, t),
            if reads.is_empty() { "-".into() } else { reads }
        );
    }
    let _ = writeln!(out);
    for kind in TaskKind::ALL {
        let cost: f64 = graph
            .tasks
            .iter()
            .filter(|t| t.kind == kind)
            .map(|t| task_cost(shot, t))
            .sum();
        let _ = writeln!(
            out,
            "{:>4} {} tasks, {cost:.1} Mpx",
            graph.count(kind),
            kind.name()
        );
    }
    out
}
