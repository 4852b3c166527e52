//! Object Search and Embodied QA (paper, section V-A): a wheeled robot in an apartment,
//! commanded by text: an object's name or a question.
//!
//! The paper's apartment is a real indoor dataset that cannot be had here, so this is a
//! synthetic one of the same structure ([`layout`]): rooms joined by doors, furniture, products
//! on the furniture, a grid of positions with 12 headings (30° apart) and a grey first-person
//! view rendered at each ([`render`]). Six actions: forward, backward, left and right by one
//! cell relative to the heading (the axis nearest to it), and rotation by 30° either way; a
//! move into a wall or furniture leaves the state unchanged.
//!
//! - **Object Search**: goal *i* is a product's name; it holds where the product is seen
//!   unoccluded, close and near the image centre.
//! - **Embodied QA**: goals are questions written from the scene graph ([`questions`]); one
//!   holds where every object it names is seen and close, i.e. where it can be answered.
//!
//! Goal inputs are the texts' SBERT vectors ([`crate::goal_vectors`]).

mod benchmark;
mod catalogue;
mod layout;
pub mod map;
pub mod questions;
mod render;

use std::borrow::Cow;

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::env::{EpisodeRng, GoalId};
use crate::error::{ConfigError, check_range, check_world_size};
use crate::goal_vectors::{self, SBERT_DIM};
use crate::input_rows::InputRows;
use crate::spec::{EnvSpec, ImageShape, InputForm};
use crate::tabular::{GoalMdp, MdpParts};
pub use catalogue::{PRODUCTS, Product};
pub use layout::{CELL_METRES, Cell, Layout};
use questions::Question;
pub use render::ObjectView;
use render::{Camera, Renderer};

pub use benchmark::{EmbodiedQa, ObjectSearch};

pub const OBJECT_SEARCH: &str = "object-search";
pub const EMBODIED_QA: &str = "embodied-qa";

/// The six actions, in action-index order.
pub const ACTION_NAMES: [&str; 6] = ["forward", "backward", "left", "right", "turn-right", "turn-left"];
/// Headings per full turn (30° steps, as in the paper).
pub const HEADINGS: usize = 12;
/// Object Search: the share of a product's pixels that must be seen for it to count as unoccluded.
const UNOCCLUDED: f32 = 0.8;
/// Embodied QA: the share of each named object's pixels that must be seen to answer.
const ANSWERABLE: f32 = 0.5;

/// The presets, in the order `env list` shows them.
pub const PRESETS: [&str; 3] = ["paper", "small", "tiny"];

/// Which of the two benchmarks an apartment serves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    ObjectSearch,
    EmbodiedQa,
}

impl Task {
    pub fn name(self) -> &'static str {
        match self {
            Task::ObjectSearch => OBJECT_SEARCH,
            Task::EmbodiedQa => EMBODIED_QA,
        }
    }
}

/// Every size of the two benchmarks; the presets are values of it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApartmentConfig {
    /// Rooms, 1 to 6, laid out on a grid and joined by doors.
    pub rooms: usize,
    /// Side of each room's interior, in cells of 0.5 m.
    pub room_cells: usize,
    /// Products placed on the furniture.
    pub objects: usize,
    /// Object Search: how many goal texts (each names one product); Embodied QA: how many
    /// questions.
    pub goals: usize,
    /// Object Search: goal texts that name each goal product, in different words: the goals are
    /// `goals / wordings_per_object` distinct products, goal g naming product g mod that many
    /// in the words of [`WORDINGS`]`[g / that many]`, so that several goal inputs share one
    /// product's goal states. 1, in every preset (a product's name alone); Embodied QA takes 1 only.
    #[serde(default = "one_wording_per_object")]
    pub wordings_per_object: usize,
    /// How many of the goals are held out: never commanded in training, only in evaluation.
    pub held_out_goals: usize,
    /// Episode length limit T.
    pub max_steps: usize,
    /// How close (centimetres on the floor plan) a product must be to count as found or answerable.
    pub goal_distance_cm: usize,
    pub image_height: usize,
    pub image_width: usize,
    /// Object Search: a file of product names, one per line; Embodied QA: a file of question
    /// templates (see `questions`). Empty: the built-in ones.
    pub goal_texts: String,
    /// Seed of the world: rooms, furniture, products, pictures, and which questions are asked.
    pub layout_seed: u64,
}

impl ApartmentConfig {
    /// A named preset of `task`: `paper` (the paper's scale), `small` (the reproduction study on
    /// a 2-core CPU) or `tiny` (learning tests in CI).
    pub fn preset(task: Task, name: &str) -> Result<Self, ConfigError> {
        let paper = Self {
            rooms: 6,
            room_cells: 9,
            objects: 24,
            goals: match task {
                Task::ObjectSearch => 24,
                Task::EmbodiedQa => 138,
            },
            wordings_per_object: 1,
            held_out_goals: 0,
            max_steps: 100,
            goal_distance_cm: 150,
            image_height: 48,
            image_width: 48,
            goal_texts: String::new(),
            layout_seed: 0,
        };
        match name {
            "paper" => Ok(paper),
            "small" => Ok(Self {
                rooms: 2,
                room_cells: 5,
                objects: 6,
                goals: match task {
                    Task::ObjectSearch => 6,
                    Task::EmbodiedQa => 16,
                },
                max_steps: 40,
                ..paper
            }),
            "tiny" => Ok(Self {
                rooms: 1,
                room_cells: 5,
                objects: 3,
                goals: match task {
                    Task::ObjectSearch => 3,
                    Task::EmbodiedQa => 6,
                },
                max_steps: 25,
                ..paper
            }),
            _ => Err(ConfigError::UnknownPreset {
                env: task.name().into(),
                name: name.into(),
                accepted: PRESETS.join(", "),
            }),
        }
    }

    /// The size of the robot's camera images, its observations.
    pub fn image_shape(&self) -> ImageShape {
        ImageShape::new(self.image_height, self.image_width)
    }

    pub fn spec(&self) -> EnvSpec {
        EnvSpec {
            observation: InputForm::Image(self.image_shape()),
            goal: InputForm::Vector { dim: SBERT_DIM },
            num_actions: ACTION_NAMES.len(),
            max_steps: self.max_steps,
        }
    }

    pub fn validate(&self, task: Task) -> Result<(), ConfigError> {
        check_range("rooms", self.rooms, 1, 6)?;
        check_range("room_cells", self.room_cells, 3, 30)?;
        check_range("objects", self.objects, 1, 64)?;
        check_range("image_height", self.image_height, 16, 512)?;
        check_range("image_width", self.image_width, 16, 512)?;
        check_range("max_steps", self.max_steps, 1, 1_000_000)?;
        check_range("goal_distance_cm", self.goal_distance_cm, 50, 1000)?;
        if task == Task::ObjectSearch {
            check_range("wordings_per_object", self.wordings_per_object, 1, WORDINGS.len())?;
            let per_object = self.wordings_per_object;
            if per_object == 1 {
                check_range("goals", self.goals, 1, self.objects)?;
            } else if !self.goals.is_multiple_of(per_object)
                || !(1..=self.objects).contains(&(self.goals / per_object))
            {
                return Err(ConfigError::invalid(
                    "goals",
                    self.goals,
                    format!(
                        "accepted multiples of wordings_per_object = {per_object} up to {} (objects = {} named {per_object} ways each)",
                        self.objects * per_object,
                        self.objects
                    ),
                ));
            }
        } else {
            check_range("goals", self.goals, 1, 10_000)?;
            if self.wordings_per_object != 1 {
                return Err(ConfigError::invalid(
                    "wordings_per_object",
                    self.wordings_per_object,
                    "accepted 1 for Embodied QA (a question is worded once; the setting is Object Search's)",
                ));
            }
        }
        if self.held_out_goals >= self.goals {
            return Err(ConfigError::invalid(
                "held_out_goals",
                self.held_out_goals,
                format!("accepted 0 to {} (at least one goal must be left for training)", self.goals - 1),
            ));
        }
        // At most every cell of every room, at each heading (furniture takes some).
        let states = self.rooms * self.room_cells * self.room_cells * HEADINGS;
        let shape = self.image_shape();
        check_world_size(states, shape, || {
            format!(
                "the images of its up to {states} states (rooms × room_cells² × {HEADINGS} headings = {} × {}² × {HEADINGS}) at {shape}",
                self.rooms, self.room_cells
            )
        })
    }

    /// The products to place: the built-in ones, or the names of `goal_texts` (Object Search).
    fn products(&self, task: Task) -> Result<Vec<Product>, ConfigError> {
        if task == Task::EmbodiedQa || self.goal_texts.is_empty() {
            if self.objects > PRODUCTS.len() {
                return Err(ConfigError::invalid(
                    "objects",
                    self.objects,
                    format!("accepted 1 to {} (the built-in products)", PRODUCTS.len()),
                ));
            }
            return Ok(PRODUCTS[..self.objects].to_vec());
        }
        let names = read_lines(&self.goal_texts)?;
        let mut seen = std::collections::BTreeSet::new();
        if let Some(twice) = names.iter().find(|name| !seen.insert(name.as_str())) {
            return Err(ConfigError::invalid(
                "goal_texts",
                &self.goal_texts,
                format!("it names '{twice}' twice (accepted: distinct product names, one per line)"),
            ));
        }
        if names.len() < self.objects {
            return Err(ConfigError::invalid(
                "goal_texts",
                &self.goal_texts,
                format!("it names {} products, but objects = {}", names.len(), self.objects),
            ));
        }
        // A user's names take the built-in products' looks; each is a family of its own.
        Ok(names
            .into_iter()
            .take(self.objects)
            .zip(PRODUCTS.iter().cycle())
            .map(|(name, looks)| Product {
                name: Cow::Owned(name.clone()),
                family: Cow::Owned(name),
                ..looks.clone()
            })
            .collect())
    }

    /// The apartment and its goals' texts and goal states, before any text is embedded.
    pub fn generate(&self, task: Task) -> Result<(Apartment, Vec<TextGoal>), ConfigError> {
        self.validate(task)?;
        let products = self.products(task)?;
        let mut last_problem = String::new();
        // A layout where some goal cannot be reached or seen is redrawn from the next stream.
        for attempt in 0..32 {
            let mut rng = EpisodeRng::seed_from_u64(self.layout_seed);
            rng.set_stream(attempt);
            let layout = match Layout::generate(self.rooms, self.room_cells, &products, &mut rng) {
                Ok(layout) => layout,
                Err(problem) => {
                    last_problem = problem.0;
                    continue;
                }
            };
            let apartment = Apartment::new(layout, self.image_shape());
            let close = self.goal_distance_cm as f32 / 100.0;
            let goals = match task {
                Task::ObjectSearch => {
                    apartment.object_search_goals(self.goals, self.wordings_per_object, close)
                }
                Task::EmbodiedQa => {
                    let templates = questions::templates(&self.goal_texts)?;
                    apartment.embodied_qa_goals(&templates, self.goals, close, &mut rng)
                }
            };
            match goals {
                Ok(goals) => return Ok((apartment, goals)),
                Err(problem) => last_problem = problem,
            }
        }
        Err(ConfigError::invalid(
            "layout_seed",
            self.layout_seed,
            format!(
                "no apartment of this size works in 32 tries ({last_problem}); try more rooms, larger rooms or fewer goals"
            ),
        ))
    }

    /// Renders every state, embeds the goal texts and assembles the world.
    pub fn build(&self, task: Task) -> Result<GoalMdp, ConfigError> {
        let (apartment, goals) = self.generate(task)?;
        let texts: Vec<String> = goals.iter().map(|g| g.text.clone()).collect();
        let vectors = goal_vectors::embed(&texts)?;
        let parts = MdpParts {
            name: task.name().into(),
            spec: self.spec(),
            layout_seed: self.layout_seed,
            transitions: apartment.transitions(),
            state_labels: (0..apartment.num_states() as u32).map(|s| apartment.state_label(s)).collect(),
            observations: InputRows::Images(apartment.observations),
            goal_inputs: InputRows::Vectors(vectors),
            goal_labels: goals.iter().map(TextGoal::label).collect(),
            goal_states: goals.into_iter().map(|g| g.states).collect(),
            // Goals are in random order already, so the last ones are a random split.
            held_out: (self.goals - self.held_out_goals..self.goals).map(|g| GoalId(g as u32)).collect(),
        };
        GoalMdp::new(parts)
            .map_err(|error| ConfigError::invalid("layout_seed", self.layout_seed, error.to_string()))
    }
}

fn one_wording_per_object() -> usize {
    1
}

/// The ways an Object Search goal names its product (`wordings_per_object`): the product's name
/// alone first (so one wording is the preset's goals), then the name in a sentence or beside
/// the product's looks as the world draws them.
pub const WORDINGS: [&str; 8] = [
    "{name}",
    "find the {name}",
    "the {color} {kind}: {name}",
    "go to the {name}",
    "where is the {name}",
    "a {material} {kind}, {name}",
    "look for the {name}",
    "show me the {color} {name}",
];

/// `wording` filled in with `product`'s name and looks.
fn worded(wording: &str, product: &Product) -> String {
    wording
        .replace("{name}", &product.name)
        .replace("{color}", product.color)
        .replace("{kind}", product.kind)
        .replace("{material}", product.material)
}

/// A goal given as text, with the states where it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct TextGoal {
    pub text: String,
    /// Embodied QA: the answer; Object Search: none.
    pub answer: Option<String>,
    pub states: Vec<u32>,
}

impl TextGoal {
    fn label(&self) -> String {
        match &self.answer {
            Some(answer) => format!("{} ({answer})", self.text),
            None => self.text.clone(),
        }
    }
}

/// An apartment with every state rendered: states are (free cell, heading) pairs.
pub struct Apartment {
    pub layout: Layout,
    /// The free cells, in state order: state = cell index × HEADINGS + heading.
    pub cells: Vec<(usize, usize)>,
    cell_index: Vec<Option<u32>>,
    pub observations: Vec<u8>,
    /// What each state's view shows of each product.
    pub views: Vec<Vec<ObjectView>>,
    pub shape: ImageShape,
}

impl Apartment {
    fn new(layout: Layout, shape: ImageShape) -> Self {
        let cells = layout.free_cells();
        let mut cell_index = vec![None; layout.width * layout.height];
        for (i, &(x, y)) in cells.iter().enumerate() {
            cell_index[y * layout.width + x] = Some(i as u32);
        }
        let states = cells.len() * HEADINGS;
        let mut observations = vec![0; states * shape.len()];
        let mut views = Vec::with_capacity(states);
        let mut renderer = Renderer::new(&layout, shape);
        let mut seen = Vec::new();
        for (state, image) in observations.chunks_exact_mut(shape.len()).enumerate() {
            renderer.render(camera(&cells, state as u32), image, &mut seen);
            views.push(seen.clone());
        }
        drop(renderer);
        Self { layout, cells, cell_index, observations, views, shape }
    }

    pub fn num_states(&self) -> usize {
        self.cells.len() * HEADINGS
    }

    /// The camera of `state`.
    pub fn camera(&self, state: u32) -> (f32, f32, f32) {
        let c = camera(&self.cells, state);
        (c.x, c.y, c.heading)
    }

    fn state_label(&self, state: u32) -> String {
        let (x, y) = self.cells[state as usize / HEADINGS];
        let room = match self.layout.cell(x, y) {
            layout::Cell::Floor { room } => self.layout.rooms[room as usize].kind.name,
            _ => "?",
        };
        format!("{room} at ({x}, {y}) facing {}°", (state as usize % HEADINGS) * 360 / HEADINGS)
    }

    /// The next state of every (state, action): moves along the grid axis nearest to the
    /// heading (east, south, west, north), blocked by walls and furniture; turns by 30°.
    fn transitions(&self) -> Vec<u32> {
        let mut next = Vec::with_capacity(self.num_states() * ACTION_NAMES.len());
        for state in 0..self.num_states() {
            let (cell, heading) = (state / HEADINGS, state % HEADINGS);
            let axis = (heading * 4 + HEADINGS / 2) / HEADINGS % 4; // nearest of E, S, W, N
            let (x, y) = self.cells[cell];
            let moved = |direction: usize| {
                let (dx, dy) = [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)][direction % 4];
                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                let target = (nx >= 0
                    && ny >= 0
                    && (nx as usize) < self.layout.width
                    && (ny as usize) < self.layout.height)
                    .then(|| self.cell_index[ny as usize * self.layout.width + nx as usize])
                    .flatten();
                target.map_or(state as u32, |c| c * HEADINGS as u32 + heading as u32)
            };
            let turned = |by: usize| (cell * HEADINGS + (heading + by) % HEADINGS) as u32;
            next.extend([
                moved(axis),
                moved(axis + 2),
                moved(axis + 3),
                moved(axis + 1),
                turned(1),
                turned(HEADINGS - 1),
            ]);
        }
        next
    }

    /// Object Search: the first `goals` products, each holding where it is seen unoccluded,
    /// within `close` metres and with its centre in the middle half of the view.
    fn object_search_goals(
        &self,
        goals: usize,
        wordings: usize,
        close: f32,
    ) -> Result<Vec<TextGoal>, String> {
        let width = self.shape.width as f32;
        let named: Vec<TextGoal> = (0..goals / wordings)
            .map(|object| {
                let states: Vec<u32> = self.states_where(|views| {
                    views.iter().any(|v| {
                        v.object as usize == object
                            && v.visible_fraction() >= UNOCCLUDED
                            && v.distance <= close
                            && (width / 4.0..=width * 3.0 / 4.0).contains(&v.centre_x)
                    })
                });
                let name = &self.layout.objects[object].product.name;
                if states.is_empty() {
                    return Err(format!("'{name}' is nowhere seen close and centred"));
                }
                Ok(TextGoal { text: name.to_string(), answer: None, states })
            })
            .collect::<Result<_, _>>()?;
        let reworded = |wording: &str, (object, goal): (usize, &TextGoal)| TextGoal {
            text: worded(wording, &self.layout.objects[object].product),
            ..goal.clone()
        };
        Ok(WORDINGS[..wordings]
            .iter()
            .flat_map(|wording| named.iter().enumerate().map(|goal| reworded(wording, goal)))
            .collect())
    }

    /// The states where every object of `named` is seen (half its pixels) within `close` metres.
    fn answerable_states(&self, named: &[u16], close: f32) -> Vec<u32> {
        self.states_where(|views| {
            named.iter().all(|&object| {
                views
                    .iter()
                    .any(|v| v.object == object && v.visible_fraction() >= ANSWERABLE && v.distance <= close)
            })
        })
    }

    fn embodied_qa_goals(
        &self,
        templates: &[questions::Template],
        goals: usize,
        close: f32,
        rng: &mut EpisodeRng,
    ) -> Result<Vec<TextGoal>, String> {
        let candidates = questions::generate(&self.layout, templates);
        let mut answerable: Vec<TextGoal> = candidates
            .into_iter()
            .filter_map(|Question { text, answer, named }| {
                let states = self.answerable_states(&named, close);
                (!states.is_empty() && states.len() < self.num_states()).then_some(TextGoal {
                    text,
                    answer: Some(answer),
                    states,
                })
            })
            .collect();
        if answerable.len() < goals {
            return Err(format!(
                "only {} questions can be answered somewhere, {goals} asked for",
                answerable.len()
            ));
        }
        let chosen = rand::seq::index::sample(rng, answerable.len(), goals).into_vec();
        let mut picked: Vec<Option<TextGoal>> = answerable.drain(..).map(Some).collect();
        Ok(chosen.into_iter().map(|i| picked[i].take().expect("distinct indices")).collect())
    }

    fn states_where(&self, holds: impl Fn(&[ObjectView]) -> bool) -> Vec<u32> {
        (0..self.num_states() as u32).filter(|&s| holds(&self.views[s as usize])).collect()
    }
}

fn camera(cells: &[(usize, usize)], state: u32) -> Camera {
    let (x, y) = cells[state as usize / HEADINGS];
    let heading = (state as usize % HEADINGS) as f32 * std::f32::consts::TAU / HEADINGS as f32;
    Camera { x: (x as f32 + 0.5) * CELL_METRES, y: (y as f32 + 0.5) * CELL_METRES, heading }
}

/// The non-empty lines of a text file, trimmed; `#` starts a comment line.
fn read_lines(path: &str) -> Result<Vec<String>, ConfigError> {
    let text =
        std::fs::read_to_string(path).map_err(|error| ConfigError::unreadable("goal_texts", path, error))?;
    Ok(text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(String::from)
        .collect())
}
