//! Object Manipulation (paper, section V-A): rotate a 3-D object to the pose shown in a goal
//! image of another scene.
//!
//! A state is an orientation from a discrete set in which every state is a *different*
//! rotation: yaw and roll wrap around in `yaw_steps` and `roll_steps` steps, pitch takes
//! `pitch_steps` values strictly inside (−90°, 90°) and a pitch step past the end leaves the
//! state unchanged. (A plain Euler grid with all three angles wrapping is not: (y, p, r) and
//! (y+180°, 180°−p, r+180°) are one rotation, and pitch ±90° collapses many triples, so the
//! agent could not tell some goal states from non-goal states.) Six actions turn the object
//! by ±1 step about the pitch, yaw and roll axes.
//!
//! Each goal is a pose; its input is the object at that pose in the goal's own scene
//! ([`scene`]). The goals' poses are distinct unless `images_per_pose` gives each several. The goal holds exactly at that orientation; starts are uniform over the
//! other orientations.

mod benchmark;
mod geometry;
mod mesh;
mod raster;
mod scene;

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::env::{EpisodeRng, GoalId};
use crate::error::{ConfigError, check_range, check_world_size};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, ImageShape, InputForm};
use crate::tabular::{GoalMdp, MdpParts};
use geometry::Rotation;
use raster::Renderer;
use scene::Scene;

pub use benchmark::ObjectManipulation;

pub const NAME: &str = "object-manipulation";

fn one_image_per_pose() -> usize {
    1
}

/// The six actions, in action-index order.
pub const ACTION_NAMES: [&str; 6] = ["pitch+", "pitch-", "yaw+", "yaw-", "roll+", "roll-"];

/// Every size of the benchmark; the presets are values of it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectManipulationConfig {
    /// Yaw steps around the full circle (K); yaw wraps around.
    pub yaw_steps: usize,
    /// Pitch values, evenly spaced strictly inside (−90°, 90°) (K/2); pitch does not wrap.
    pub pitch_steps: usize,
    /// Roll steps around the full circle (K); 1 means no roll.
    pub roll_steps: usize,
    /// Number of goals: goal images, each in a scene of its own.
    pub goals: usize,
    /// Goals that show each goal pose: the goals are `goals / images_per_pose` distinct poses,
    /// goal g showing pose g mod that many, so that several goal inputs share one goal state
    /// (the paper's explanation of PI-Goal's gains). 1, in every preset: a pose per goal.
    #[serde(default = "one_image_per_pose")]
    pub images_per_pose: usize,
    /// How many of the goals are held out: never commanded in training, only in evaluation.
    pub held_out_goals: usize,
    /// Episode length limit T.
    pub max_steps: usize,
    pub image_height: usize,
    pub image_width: usize,
    /// Seed of the world: which poses are goals, and every goal's scene.
    pub layout_seed: u64,
}

/// The presets, in the order `env list` shows them.
pub const PRESETS: [&str; 3] = ["paper", "small", "tiny"];

impl ObjectManipulationConfig {
    /// A named preset: `paper` (as in the paper), `small` (the reproduction study on a 2-core
    /// CPU) or `tiny` (learning tests in CI).
    pub fn preset(name: &str) -> Result<Self, ConfigError> {
        let base = Self {
            yaw_steps: 12,
            pitch_steps: 6,
            roll_steps: 12,
            goals: 500,
            images_per_pose: 1,
            held_out_goals: 0,
            max_steps: 100,
            image_height: 48,
            image_width: 48,
            layout_seed: 0,
        };
        match name {
            "paper" => Ok(base),
            // Sized by measurement for 50,000-step runs on a 2-core CPU: plain DQN reaches a
            // greedy success of about 0.45 against the random policy's 0.17. A world of 128
            // poses did not rise above random within 35,000 steps; 36×36 (the convolutional
            // torso's smallest input) trains about twice as fast as 48×48.
            "small" => Ok(Self {
                yaw_steps: 8,
                pitch_steps: 4,
                roll_steps: 2,
                goals: 24,
                max_steps: 20,
                image_height: 36,
                image_width: 36,
                ..base
            }),
            "tiny" => {
                Ok(Self { yaw_steps: 8, pitch_steps: 4, roll_steps: 1, goals: 8, max_steps: 15, ..base })
            }
            _ => Err(ConfigError::UnknownPreset {
                env: NAME.into(),
                name: name.into(),
                accepted: PRESETS.join(", "),
            }),
        }
    }

    pub fn num_states(&self) -> usize {
        self.yaw_steps * self.pitch_steps * self.roll_steps
    }

    /// The size of every image: the observations and the goal images alike.
    pub fn image_shape(&self) -> ImageShape {
        ImageShape::new(self.image_height, self.image_width)
    }

    pub fn spec(&self) -> EnvSpec {
        let shape = self.image_shape();
        EnvSpec {
            observation: InputForm::Image(shape),
            goal: InputForm::Image(shape),
            num_actions: ACTION_NAMES.len(),
            max_steps: self.max_steps,
        }
    }

    /// Checks that the sizes can work.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("yaw_steps", self.yaw_steps, 2, 360)?;
        check_range("pitch_steps", self.pitch_steps, 1, 180)?;
        check_range("roll_steps", self.roll_steps, 1, 360)?;
        check_range("image_height", self.image_height, 8, 512)?;
        check_range("image_width", self.image_width, 8, 512)?;
        check_range("max_steps", self.max_steps, 1, 1_000_000)?;
        let states = self.num_states();
        check_range("images_per_pose", self.images_per_pose, 1, 10_000)?;
        let per_pose = self.images_per_pose;
        if self.goals == 0 || !self.goals.is_multiple_of(per_pose) || self.goals / per_pose >= states {
            let most = (states - 1) * per_pose;
            let accepted = if per_pose == 1 {
                format!("accepted 1 to {most} (fewer than the {states} states, so every goal has a start)")
            } else {
                format!(
                    "accepted multiples of images_per_pose = {per_pose} up to {most} (fewer goal \
                     poses than the {states} states, so every goal has a start)"
                )
            };
            return Err(ConfigError::invalid("goals", self.goals, accepted));
        }
        if self.held_out_goals >= self.goals {
            return Err(ConfigError::invalid(
                "held_out_goals",
                self.held_out_goals,
                format!(
                    "accepted 0 to {} (at least one of the {} goals must be left for training)",
                    self.goals - 1,
                    self.goals
                ),
            ));
        }
        let shape = self.image_shape();
        check_world_size(states + self.goals, shape, || {
            format!(
                "the images of its {states} states (yaw_steps × pitch_steps × roll_steps = {} × {} × {}) and {} goals at {shape}",
                self.yaw_steps, self.pitch_steps, self.roll_steps, self.goals
            )
        })
    }

    /// Renders every state and goal and assembles the world.
    pub fn build(&self) -> Result<GoalMdp, ConfigError> {
        self.validate()?;
        let spec = self.spec();
        let shape = self.image_shape();
        let poses = Poses::new(self);
        let mut renderer = Renderer::new(mesh::iron(), shape);

        let mut observations = vec![0; poses.count() * shape.len()];
        let agent_scene = Scene::agent();
        for (state, image) in observations.chunks_exact_mut(shape.len()).enumerate() {
            renderer.render(&poses.rotation(state), &agent_scene, image);
        }

        let mut layout_rng = EpisodeRng::seed_from_u64(self.layout_seed);
        let distinct_poses = self.goals / self.images_per_pose;
        let drawn = rand::seq::index::sample(&mut layout_rng, poses.count(), distinct_poses).into_vec();
        let goal_poses: Vec<usize> = (0..self.goals).map(|goal| drawn[goal % distinct_poses]).collect();
        let mut goal_images = vec![0; self.goals * shape.len()];
        for (goal, (&pose, image)) in
            goal_poses.iter().zip(goal_images.chunks_exact_mut(shape.len())).enumerate()
        {
            let mut scene_rng = EpisodeRng::seed_from_u64(self.layout_seed);
            scene_rng.set_stream(1 + goal as u64);
            let scene = Scene::random_goal_scene(&mut scene_rng);
            renderer.render(&poses.rotation(pose), &scene, image);
            scene.add_pixel_noise(image, &mut scene_rng);
        }

        let parts = MdpParts {
            name: NAME.into(),
            spec,
            layout_seed: self.layout_seed,
            observations: InputRows::Images(observations),
            transitions: (0..poses.count()).flat_map(|s| poses.neighbours(s)).map(|s| s as u32).collect(),
            goal_inputs: InputRows::Images(goal_images),
            goal_states: goal_poses.iter().map(|&pose| vec![pose as u32]).collect(),
            goal_labels: goal_poses
                .iter()
                .enumerate()
                .map(|(goal, &pose)| format!("{} in scene {goal}", poses.label(pose)))
                .collect(),
            state_labels: (0..poses.count()).map(|s| poses.label(s)).collect(),
            // The goal poses are in random order already, so the last ones are a random split
            // (of goal inputs: with several images per pose, a held-out goal's pose is another
            // goal's too).
            held_out: (self.goals - self.held_out_goals..self.goals).map(|g| GoalId(g as u32)).collect(),
        };
        Ok(GoalMdp::new(parts).expect("object manipulation builds a well-formed world"))
    }
}

/// The orientation grid: state index = (yaw · pitch_steps + pitch) · roll_steps + roll.
struct Poses {
    yaw_steps: usize,
    pitch_steps: usize,
    roll_steps: usize,
}

impl Poses {
    fn new(config: &ObjectManipulationConfig) -> Self {
        Self { yaw_steps: config.yaw_steps, pitch_steps: config.pitch_steps, roll_steps: config.roll_steps }
    }

    fn count(&self) -> usize {
        self.yaw_steps * self.pitch_steps * self.roll_steps
    }

    fn index(&self, yaw: usize, pitch: usize, roll: usize) -> usize {
        (yaw * self.pitch_steps + pitch) * self.roll_steps + roll
    }

    fn coordinates(&self, state: usize) -> (usize, usize, usize) {
        let roll = state % self.roll_steps;
        let pitch = state / self.roll_steps % self.pitch_steps;
        (state / (self.roll_steps * self.pitch_steps), pitch, roll)
    }

    /// Angles in degrees; pitch values sit at the centres of equal slices of (−90°, 90°).
    fn angles(&self, state: usize) -> (f32, f32, f32) {
        let (yaw, pitch, roll) = self.coordinates(state);
        (
            yaw as f32 * 360.0 / self.yaw_steps as f32,
            -90.0 + (pitch as f32 + 0.5) * 180.0 / self.pitch_steps as f32,
            roll as f32 * 360.0 / self.roll_steps as f32,
        )
    }

    fn rotation(&self, state: usize) -> Rotation {
        let (yaw, pitch, roll) = self.angles(state);
        Rotation::from_yaw_pitch_roll(yaw, pitch, roll)
    }

    fn label(&self, state: usize) -> String {
        let (yaw, pitch, roll) = self.angles(state);
        format!("yaw {yaw}° pitch {pitch}° roll {roll}°")
    }

    /// The next state for each action of [`ACTION_NAMES`].
    fn neighbours(&self, state: usize) -> [usize; 6] {
        let (yaw, pitch, roll) = self.coordinates(state);
        let (y, p, r) = (self.yaw_steps, self.pitch_steps, self.roll_steps);
        [
            self.index(yaw, (pitch + 1).min(p - 1), roll),
            self.index(yaw, pitch.saturating_sub(1), roll),
            self.index((yaw + 1) % y, pitch, roll),
            self.index((yaw + y - 1) % y, pitch, roll),
            self.index(yaw, pitch, (roll + 1) % r),
            self.index(yaw, pitch, (roll + r - 1) % r),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis;
    use crate::env::{GoalPool, InputRow};

    fn preset(name: &str) -> ObjectManipulationConfig {
        ObjectManipulationConfig::preset(name).unwrap()
    }

    #[test]
    fn every_state_looks_different_in_every_preset() {
        for name in PRESETS {
            let world = preset(name).build().unwrap();
            let aliasing = analysis::aliasing(&world);
            assert_eq!(aliasing.distinct_observations, world.num_states(), "{name}");
            assert_eq!(world.num_states(), preset(name).num_states());
        }
    }

    #[test]
    fn presets_have_the_documented_sizes() {
        let sizes = |c: ObjectManipulationConfig| {
            (c.num_states(), c.goals, c.max_steps, c.image_height, c.image_width)
        };
        assert_eq!(sizes(preset("paper")), (864, 500, 100, 48, 48));
        assert_eq!(sizes(preset("small")), (64, 24, 20, 36, 36));
        assert_eq!(sizes(preset("tiny")), (32, 8, 15, 48, 48));
    }

    #[test]
    fn actions_turn_by_one_step_yaw_and_roll_wrap_and_pitch_stops_at_its_ends() {
        let poses = Poses::new(&ObjectManipulationConfig { roll_steps: 8, ..preset("small") });
        let top = poses.index(7, 3, 7);
        let [pitch_up, pitch_down, yaw_up, yaw_down, roll_up, roll_down] = poses.neighbours(top);
        assert_eq!(pitch_up, top, "pitch past its last value leaves the state unchanged");
        assert_eq!(poses.coordinates(pitch_down), (7, 2, 7));
        assert_eq!(poses.coordinates(yaw_up), (0, 3, 7));
        assert_eq!(poses.coordinates(yaw_down), (6, 3, 7));
        assert_eq!(poses.coordinates(roll_up), (7, 3, 0));
        assert_eq!(poses.coordinates(roll_down), (7, 3, 6));
        assert_eq!(poses.neighbours(poses.index(0, 0, 0))[1], poses.index(0, 0, 0));
        assert_eq!(poses.angles(poses.index(2, 0, 1)), (90.0, -67.5, 45.0));
    }

    #[test]
    fn goals_are_distinct_poses_shown_in_their_own_scenes() {
        let world = preset("small").build().unwrap();
        let stats = analysis::goal_states(&world);
        assert_eq!((stats.min, stats.max, stats.goals_sharing), (1, 1, 0));
        for goal in world.all_goals() {
            let InputRow::Image(goal_image) = world.goal_input(goal) else { panic!("image goals") };
            let InputRow::Image(goal_state) = world.observation(world.goal_states(goal)[0]) else {
                panic!("image observations")
            };
            let differing = goal_image.iter().zip(goal_state).filter(|(a, b)| a != b).count();
            assert!(differing > goal_image.len() / 2, "goal {goal:?} is shown in the agent's own scene");
        }
    }

    #[test]
    fn several_images_per_pose_share_goal_states_in_scenes_of_their_own() {
        let one = preset("small").build().unwrap();
        let world =
            ObjectManipulationConfig { goals: 96, images_per_pose: 4, ..preset("small") }.build().unwrap();
        let stats = analysis::goal_states(&world);
        assert_eq!((world.num_goals(), stats.max, stats.goals_sharing), (96, 1, 96));
        for goal in world.all_goals() {
            let pose = GoalId(goal.0 % 24);
            assert_eq!(
                world.goal_states(goal),
                one.goal_states(pose),
                "goal {goal:?} shows the preset's pose"
            );
            if goal.0 >= 24 {
                assert_ne!(
                    world.goal_input(goal),
                    world.goal_input(pose),
                    "goal {goal:?} has a scene of its own"
                );
            } else {
                assert_eq!(world.goal_input(goal), one.goal_input(goal), "one image per pose is the preset");
            }
        }
    }

    #[test]
    fn the_layout_seed_decides_the_world_and_nothing_else_does() {
        let base = preset("tiny");
        let a = base.build().unwrap();
        let b = base.build().unwrap();
        let c = ObjectManipulationConfig { layout_seed: 1, ..base }.build().unwrap();
        let goal_inputs =
            |w: &GoalMdp| w.all_goals().map(|g| format!("{:?}", w.goal_input(g))).collect::<Vec<_>>();
        let goal_states = |w: &GoalMdp| w.all_goals().map(|g| w.goal_states(g).to_vec()).collect::<Vec<_>>();
        assert_eq!(goal_inputs(&a), goal_inputs(&b));
        assert_eq!(goal_states(&a), goal_states(&b));
        assert_ne!(goal_states(&a), goal_states(&c));
        // The agent's own scene does not depend on the layout.
        assert_eq!(a.observation(5), c.observation(5));
    }

    #[test]
    fn every_goal_is_reachable_within_t_from_every_start() {
        for name in ["small", "tiny"] {
            let world = preset(name).build().unwrap();
            let reach = analysis::reachability(&world);
            assert!(reach.all_within_limit(), "{name}: {reach:?}");
            assert_eq!(reach.histogram.iter().sum::<usize>(), world.num_goals() * (world.num_states() - 1));
        }
    }

    #[test]
    fn held_out_goals_are_split_off_the_goal_set() {
        let world = ObjectManipulationConfig { held_out_goals: 3, ..preset("tiny") }.build().unwrap();
        let (train, held_out) = (world.goals(GoalPool::Train), world.goals(GoalPool::HeldOut));
        assert_eq!((train.len(), held_out.len()), (5, 3));
        assert!(held_out.iter().all(|g| !train.contains(g)));
    }

    #[test]
    fn sizes_that_cannot_work_are_refused_with_the_accepted_range() {
        let error = |c: ObjectManipulationConfig| c.validate().unwrap_err().to_string();
        let tiny = preset("tiny");
        assert_eq!(
            error(ObjectManipulationConfig { yaw_steps: 1, ..tiny.clone() }),
            "yaw_steps = 1 cannot work: accepted 2 to 360"
        );
        assert_eq!(
            error(ObjectManipulationConfig { image_height: 0, ..tiny.clone() }),
            "image_height = 0 cannot work: accepted 8 to 512"
        );
        assert_eq!(
            error(ObjectManipulationConfig { goals: 32, ..tiny.clone() }),
            "goals = 32 cannot work: accepted 1 to 31 (fewer than the 32 states, so every goal has a start)"
        );
        assert_eq!(
            error(ObjectManipulationConfig { goals: 30, images_per_pose: 4, ..tiny.clone() }),
            "goals = 30 cannot work: accepted multiples of images_per_pose = 4 up to 124 (fewer goal poses than the 32 states, so every goal has a start)"
        );
        assert_eq!(
            error(ObjectManipulationConfig { held_out_goals: 8, ..tiny.clone() }),
            "held_out_goals = 8 cannot work: accepted 0 to 7 (at least one of the 8 goals must be left for training)"
        );
        // Refused from the sizes, before anything is rendered.
        assert_eq!(
            error(ObjectManipulationConfig {
                yaw_steps: 360,
                pitch_steps: 180,
                roll_steps: 360,
                ..tiny.clone()
            }),
            "the images of its 23328000 states (yaw_steps × pitch_steps × roll_steps = 360 × 180 × 360) and 8 goals at 48x48 would take about 53.75 GB, more than the 4.29 GB a world may hold (accepted: fewer states or smaller images)"
        );
        assert_eq!(
            ObjectManipulationConfig::preset("huge").unwrap_err().to_string(),
            "unknown preset 'huge' for object-manipulation (accepted: paper, small, tiny)"
        );
    }
}
