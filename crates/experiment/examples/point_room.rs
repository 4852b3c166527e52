//! PI-Goal on a world of your own that is not a table: a point in a square room. Its position
//! is continuous, so there is no state set to tabulate; its 36×36 view is rendered at every
//! step (or, with `position`, the agent sees the point's coordinates and the goal's as two
//! floats each, and trains with the MLP torso). Implementing [`World`] (the goal set, its
//! pools and labels, and how to make an environment) and the agent-side [`GoalEnv`] is all
//! training needs.
//!
//!     cargo run --release -p pigoal-experiment --example point_room -- 4000 [RUN_DIR] [pixels|position]
//!
//! It trains as `pigoal train` does, through [`Run`]: into a run directory (by default
//! runs/point-room-s0) with the same files, continued where it stopped if run again. The agent sees its view (a bright disc where the point is) and the goal input (the view
//! with the point at the goal's centre); a goal is reached within 0.12 of its centre. Five
//! goals train, a sixth is held out. The example prints the metrics rows, then the greedy
//! policy's success on both pools beside a random policy's on the same evaluation episodes.
//! After 4,000 steps (seed 0) it printed 0.385 on the training goals against the random
//! policy's 0.190, and 0.065 on the held-out goal against 0.170: no generalisation to it yet.
//! `crates/experiment/tests/own_world.rs` trains it in CI.

use std::sync::Arc;

use burn::tensor::Device;
use pigoal_envs::{
    EnvSpec, EpisodeLog, EpisodeRecord, EpisodeRng, GoalEnv, GoalId, GoalPool, GoalSchedule, ImageShape,
    InputForm, InputRow, RestoreError, ResumableEnv, StepOutcome, World,
};
use pigoal_experiment::{
    Choices, EVAL_SEED, Method, MetricsRow, Opened, Origin, Run, RunConfig, RunDir, RunRequest, RunWatcher,
    evaluate,
};
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Pixels per side of the view.
const SIDE: usize = 36;
/// How far one move carries the point, in room widths.
const MOVE: f32 = 0.09;
/// A goal is reached within this distance of its centre.
const RADIUS: f32 = 0.12;
/// The goals' centres; the last is held out of training.
const CENTRES: [(f32, f32); 6] =
    [(0.15, 0.15), (0.85, 0.15), (0.15, 0.85), (0.85, 0.85), (0.5, 0.5), (0.5, 0.15)];
/// Up, down, left, right.
const MOVES: [(f32, f32); 4] = [(0.0, -MOVE), (0.0, MOVE), (-MOVE, 0.0), (MOVE, 0.0)];

/// What the agent is shown of the point and of a goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// A 36×36 grey view: the convolutional torso.
    Pixels,
    /// The coordinates (x, y) in [0, 1]²: the MLP torso.
    Position,
}

/// The room: what only the world knows (where the goals are), and the goal inputs.
pub struct PointRoom {
    spec: EnvSpec,
    view: View,
    train: Vec<GoalId>,
    held_out: Vec<GoalId>,
    labels: Vec<String>,
    goal_images: Vec<Vec<u8>>,
    goal_positions: Vec<[f32; 2]>,
}

impl PointRoom {
    pub fn new(view: View) -> Self {
        let form = match view {
            View::Pixels => InputForm::Image(ImageShape::new(SIDE, SIDE)),
            View::Position => InputForm::Vector { dim: 2 },
        };
        let spec = EnvSpec { observation: form, goal: form, num_actions: MOVES.len(), max_steps: 25 };
        let goals = (0..CENTRES.len() as u32).map(GoalId);
        Self {
            spec,
            view,
            train: goals.clone().filter(|g| g.index() < CENTRES.len() - 1).collect(),
            held_out: vec![GoalId(CENTRES.len() as u32 - 1)],
            labels: CENTRES.iter().map(|(x, y)| format!("({x:.2}, {y:.2})")).collect(),
            goal_images: CENTRES.iter().map(|&(x, y)| render(x, y)).collect(),
            goal_positions: CENTRES.iter().map(|&(x, y)| [x, y]).collect(),
        }
    }
}

impl Default for PointRoom {
    fn default() -> Self {
        Self::new(View::Pixels)
    }
}

/// The view with the point at (x, y): a disc of radius 3 pixels, its edge anti-aliased.
fn render(x: f32, y: f32) -> Vec<u8> {
    let (cx, cy) = (x * SIDE as f32, y * SIDE as f32);
    (0..SIDE * SIDE)
        .map(|i| {
            let (px, py) = ((i % SIDE) as f32 + 0.5, (i / SIDE) as f32 + 0.5);
            let distance = ((px - cx).powi(2) + (py - cy).powi(2)).sqrt();
            (255.0 * (3.5 - distance).clamp(0.0, 1.0)) as u8
        })
        .collect()
}

impl World for PointRoom {
    type Env = PointRoomEnv;

    fn name(&self) -> &str {
        "point-room"
    }

    fn layout_seed(&self) -> u64 {
        0
    }

    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn goals(&self, pool: GoalPool) -> &[GoalId] {
        match pool {
            GoalPool::Train => &self.train,
            GoalPool::HeldOut => &self.held_out,
        }
    }

    fn goal_label(&self, goal: GoalId) -> &str {
        &self.labels[goal.index()]
    }

    fn env(world: &Arc<Self>, schedule: GoalSchedule) -> PointRoomEnv {
        PointRoomEnv {
            world: world.clone(),
            schedule,
            episode: None,
            view: vec![0; SIDE * SIDE],
            position: [0.0; 2],
        }
    }
}

/// The running episode: the commanded goal, where the point is, and the steps taken.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointEpisode {
    goal: GoalId,
    x: f32,
    y: f32,
    steps: usize,
}

/// One environment of the room, as the agent sees it through [`GoalEnv`].
pub struct PointRoomEnv {
    world: Arc<PointRoom>,
    schedule: GoalSchedule,
    episode: Option<PointEpisode>,
    /// The view of the point now, rendered after every reset and step ([`View::Pixels`]).
    view: Vec<u8>,
    /// Where the point is now ([`View::Position`]).
    position: [f32; 2],
}

impl PointRoomEnv {
    fn episode(&self) -> &PointEpisode {
        self.episode.as_ref().expect("no episode started: call reset first")
    }

    /// Shows the agent where the point of `episode` is, as the world's view has it.
    fn look(&mut self, episode: &PointEpisode) {
        match self.world.view {
            View::Pixels => self.view = render(episode.x, episode.y),
            View::Position => self.position = [episode.x, episode.y],
        }
    }

    fn distance_to_goal(episode: &PointEpisode) -> f32 {
        let (gx, gy) = CENTRES[episode.goal.index()];
        ((episode.x - gx).powi(2) + (episode.y - gy).powi(2)).sqrt()
    }
}

impl GoalEnv for PointRoomEnv {
    fn spec(&self) -> &EnvSpec {
        &self.world.spec
    }

    fn reset(&mut self, rng: &mut EpisodeRng) {
        let goal = self.schedule.next(self.world.goals(self.schedule.pool()), rng);
        let episode = loop {
            let start = PointEpisode { goal, x: rng.random::<f32>(), y: rng.random::<f32>(), steps: 0 };
            if Self::distance_to_goal(&start) > RADIUS {
                break start;
            }
        };
        self.look(&episode);
        self.episode = Some(episode);
    }

    fn step(&mut self, action: usize) -> StepOutcome {
        let (dx, dy) = MOVES[action];
        let max_steps = self.world.spec.max_steps;
        let mut episode = self.episode.take().expect("no episode started: call reset first");
        episode.x = (episode.x + dx).clamp(0.0, 1.0);
        episode.y = (episode.y + dy).clamp(0.0, 1.0);
        episode.steps += 1;
        let reached = Self::distance_to_goal(&episode) <= RADIUS;
        self.look(&episode);
        let steps = episode.steps;
        self.episode = Some(episode);
        StepOutcome { reached, truncated: !reached && steps >= max_steps }
    }

    fn observation(&self) -> InputRow<'_> {
        match self.world.view {
            View::Pixels => InputRow::Image(&self.view),
            View::Position => InputRow::Vector(&self.position),
        }
    }

    fn goal_input(&self) -> InputRow<'_> {
        let goal = self.episode().goal.index();
        match self.world.view {
            View::Pixels => InputRow::Image(&self.world.goal_images[goal]),
            View::Position => InputRow::Vector(&self.world.goal_positions[goal]),
        }
    }
}

impl EpisodeLog for PointRoomEnv {
    fn episode_record(&self) -> EpisodeRecord {
        EpisodeRecord { goal: self.episode().goal, pool: self.schedule.pool() }
    }
}

impl ResumableEnv for PointRoomEnv {
    type Episode = PointEpisode;

    fn episode_state(&self) -> Option<PointEpisode> {
        self.episode.clone()
    }

    fn restore_episode(&mut self, episode: PointEpisode) -> Result<(), RestoreError> {
        self.look(&episode);
        self.episode = Some(episode);
        Ok(())
    }
}

/// Prints each metrics row.
struct Print;

impl RunWatcher for Print {
    fn row(&mut self, _: usize, row: &MetricsRow) {
        let rate = |r: Option<f64>| r.map_or("-".to_string(), |r| format!("{r:.3}"));
        println!(
            "steps {:>6}  episodes {:>5}  train {:.3}  greedy {}  held-out {}",
            row.env_steps,
            row.episodes,
            row.train_success_rate,
            rate(row.eval_success_rate),
            rate(row.held_out_success_rate)
        );
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let steps: usize = args.next().map_or(Ok(4000), |s| s.parse())?;
    let out = RunDir::new(args.next().unwrap_or_else(|| "runs/point-room-s0".into()));
    let view = match args.next().as_deref() {
        None | Some("pixels") => View::Pixels,
        Some("position") => View::Position,
        Some(other) => return Err(format!("unknown view '{other}' (accepted: pixels, position)").into()),
    };
    // The run's method, seed, length, schedule and agent; its [env] table is not used, for the
    // world is this file's.
    let choices = Choices {
        method: Some(Method::PiGoal),
        steps: Some(steps),
        sets: vec!["eval_interval=1000".into(), "eval_episodes=100".into()],
        ..Choices::default()
    };
    let request = RunRequest {
        runs: vec![(RunConfig::from_choices(&choices)?, out.clone())],
        resume: true,
        device: Device::flex(),
        origin: Origin {
            pigoal_version: env!("CARGO_PKG_VERSION").into(),
            git_commit: "unknown".into(),
            command: std::env::args().collect(),
        },
    };
    let world = Arc::new(PointRoom::new(view));
    let mut run = match Run::open_with(request, |_| Ok(world.clone()))? {
        Opened::Ready(run) => run,
        Opened::Finished(_) => {
            println!("{} is finished: remove it to train afresh", out.path().display());
            return Ok(());
        }
    };
    // The run directory gets what `pigoal train` writes: config.toml, metrics.csv, TensorBoard
    // events, evaluations.jsonl, checkpoints and status.json.
    run.train(&mut Print)?;
    for pool in [GoalPool::Train, GoalPool::HeldOut] {
        let success = |epsilon| -> Result<f64, Box<dyn std::error::Error>> {
            let evaluation = evaluate(run.training().agent(), &world, pool, 200, 8, EVAL_SEED, epsilon)?;
            Ok(evaluation[0].success_rate())
        };
        println!("{pool:?} goals: greedy success {:.3}, random policy {:.3}", success(0.0)?, success(1.0)?);
    }
    Ok(())
}
