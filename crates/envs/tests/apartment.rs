//! The apartment benchmarks, Object Search and Embodied QA: determinism, moves, the goal
//! rules checked against the floor plan's geometry, the question generator, the shipped goal
//! vectors and the configuration errors.

use std::collections::HashSet;

use pigoal_envs::apartment::{
    ACTION_NAMES, Apartment, ApartmentConfig, Cell, HEADINGS, PRESETS, Task, TextGoal, questions,
};
use pigoal_envs::{ConfigError, GoalId, GoalMdp, InputRow, goal_vectors};

const FORWARD: usize = 0;
const TURN_RIGHT: usize = 4;
const TURN_LEFT: usize = 5;

fn tiny(task: Task) -> ApartmentConfig {
    ApartmentConfig::preset(task, "tiny").unwrap()
}

fn world(config: &ApartmentConfig, task: Task) -> (Apartment, Vec<TextGoal>, GoalMdp) {
    let (apartment, goals) = config.generate(task).unwrap();
    (apartment, goals, config.build(task).unwrap())
}

fn same_world(a: &GoalMdp, b: &GoalMdp) -> bool {
    a.num_states() == b.num_states()
        && (0..a.num_states() as u32).all(|s| {
            a.observation(s) == b.observation(s)
                && (0..6).all(|action| a.next_state(s, action) == b.next_state(s, action))
        })
        && a.num_goals() == b.num_goals()
        && a.all_goals().all(|g| a.goal_states(g) == b.goal_states(g) && a.goal_input(g) == b.goal_input(g))
}

#[test]
fn a_layout_seed_gives_the_same_world_every_time_and_another_seed_another() {
    let config = tiny(Task::ObjectSearch);
    let (first, second) =
        (config.build(Task::ObjectSearch).unwrap(), config.build(Task::ObjectSearch).unwrap());
    assert!(same_world(&first, &second));
    let other = ApartmentConfig { layout_seed: 7, ..config }.build(Task::ObjectSearch).unwrap();
    assert!(!same_world(&first, &other));
}

#[test]
fn moves_into_walls_or_furniture_leave_the_state_unchanged_and_turns_go_round() {
    let (apartment, _, mdp) = world(&tiny(Task::ObjectSearch), Task::ObjectSearch);
    let (mut blocked, mut moved) = (0, 0);
    for state in 0..mdp.num_states() as u32 {
        let (x, y) = apartment.cells[state as usize / HEADINGS];
        let heading = state as usize % HEADINGS;
        // Forward goes along the grid axis nearest to the heading: east, south, west, north.
        let (dx, dy) = [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)][(heading * 4 + HEADINGS / 2) / HEADINGS % 4];
        let ahead = apartment.layout.cell_at(x as i64 + dx, y as i64 + dy);
        let next = mdp.next_state(state, FORWARD);
        if matches!(ahead, Cell::Floor { .. }) {
            assert_eq!(
                apartment.cells[next as usize / HEADINGS],
                ((x as i64 + dx) as usize, (y as i64 + dy) as usize)
            );
            assert_eq!(next as usize % HEADINGS, heading, "moving keeps the heading");
            moved += 1;
        } else {
            assert_eq!(next, state, "{ahead:?} ahead of state {state} must block");
            blocked += 1;
        }
        assert_eq!(mdp.next_state(mdp.next_state(state, TURN_RIGHT), TURN_LEFT), state);
        let full_turn = (0..HEADINGS).fold(state, |s, _| mdp.next_state(s, TURN_RIGHT));
        assert_eq!(full_turn, state);
    }
    assert!(blocked > 0 && moved > 0, "blocked {blocked}, moved {moved}");
    assert_eq!(ACTION_NAMES.len(), mdp.spec().num_actions);
}

/// Distance (m) and bearing (radians, right of the heading) of product `object` from `state`.
fn bearing(apartment: &Apartment, state: u32, object: usize) -> (f32, f32) {
    let (x, y, heading) = apartment.camera(state);
    let product = &apartment.layout.objects[object];
    let (dx, dy) = (product.x - x, product.y - y);
    let forward = dx * heading.cos() + dy * heading.sin();
    let right = -dx * heading.sin() + dy * heading.cos();
    ((dx * dx + dy * dy).sqrt(), right.atan2(forward))
}

#[test]
fn object_search_goals_hold_where_the_product_is_close_centred_and_seen() {
    let config = ApartmentConfig::preset(Task::ObjectSearch, "small").unwrap();
    let (apartment, goals, mdp) = world(&config, Task::ObjectSearch);
    let close = config.goal_distance_cm as f32 / 100.0;
    // The middle half of a 60° view: within atan(tan(30°) / 2) of the heading, plus the
    // product's own half-width of slack at the edges of the band.
    let centred = (30f32.to_radians().tan() / 2.0).atan() + 0.05;
    for (goal, text_goal) in goals.iter().enumerate() {
        assert_eq!(mdp.goal_states(GoalId(goal as u32)), text_goal.states.as_slice());
        assert_eq!(text_goal.text, apartment.layout.objects[goal].product.name);
        for &state in &text_goal.states {
            let (distance, angle) = bearing(&apartment, state, goal);
            assert!(distance <= close + 1e-4, "{}: {distance} m away", text_goal.text);
            assert!(angle.abs() <= centred, "{}: {} degrees off centre", text_goal.text, angle.to_degrees());
            let view = apartment.views[state as usize].iter().find(|v| v.object as usize == goal).unwrap();
            assert!(view.visible_fraction() >= 0.8, "{}: {} seen", text_goal.text, view.visible_fraction());
        }
        // Not a goal state: the product is behind the camera, too far, off centre or hidden.
        for state in 0..mdp.num_states() as u32 {
            if text_goal.states.contains(&state) {
                continue;
            }
            let (distance, angle) = bearing(&apartment, state, goal);
            let seen = apartment.views[state as usize].iter().find(|v| v.object as usize == goal);
            let qualifies = distance <= close
                && angle.abs() < (30f32.to_radians().tan() / 2.0).atan() - 0.05
                && seen.is_some_and(|v| v.visible_fraction() >= 0.8);
            assert!(!qualifies, "{} should hold in state {state}", text_goal.text);
        }
    }
}

#[test]
fn alike_names_stand_in_different_rooms() {
    let config = ApartmentConfig::preset(Task::ObjectSearch, "paper").unwrap();
    let (apartment, _) = config.generate(Task::ObjectSearch).unwrap();
    let room_of = |name: &str| apartment.layout.objects.iter().find(|o| o.product.name == name).unwrap().room;
    assert_ne!(room_of("coca cola glass bottle"), room_of("coca cola plastic bottle"));
    assert_ne!(room_of("honey bunches of oats"), room_of("honey nut cheerios"));
    assert_ne!(room_of("tapatio hot sauce"), room_of("cholula hot sauce"));
}

#[test]
fn every_question_has_an_answer_a_goal_state_where_its_objects_are_seen_and_a_text_of_its_own() {
    for preset in PRESETS {
        let config = ApartmentConfig::preset(Task::EmbodiedQa, preset).unwrap();
        let (apartment, goals) = config.generate(Task::EmbodiedQa).unwrap();
        assert_eq!(goals.len(), config.goals, "{preset}");
        let texts: HashSet<&str> = goals.iter().map(|g| g.text.as_str()).collect();
        assert_eq!(texts.len(), goals.len(), "{preset}: two goals share a text");
        let close = config.goal_distance_cm as f32 / 100.0;
        for goal in &goals {
            assert!(goal.answer.as_ref().is_some_and(|a| !a.is_empty()), "{}", goal.text);
            assert!(!goal.states.is_empty(), "{}", goal.text);
            // Every product the question names (by name) is seen and close at its goal states.
            let named: Vec<usize> = (0..apartment.layout.objects.len())
                .filter(|&o| goal.text.contains(&*apartment.layout.objects[o].product.name))
                .collect();
            for &state in &goal.states {
                for &object in &named {
                    let (distance, _) = bearing(&apartment, state, object);
                    let view = apartment.views[state as usize].iter().find(|v| v.object as usize == object);
                    assert!(
                        distance <= close + 1e-4 && view.is_some_and(|v| v.visible_fraction() >= 0.5),
                        "{}",
                        goal.text
                    );
                }
            }
        }
    }
}

#[test]
fn different_questions_are_answered_at_one_view() {
    let config = ApartmentConfig::preset(Task::EmbodiedQa, "paper").unwrap();
    let (_, goals) = config.generate(Task::EmbodiedQa).unwrap();
    let mut by_state = std::collections::HashMap::<u32, usize>::new();
    for goal in &goals {
        for &state in &goal.states {
            *by_state.entry(state).or_default() += 1;
        }
    }
    assert!(by_state.values().any(|&n| n >= 3), "some view answers three or more questions");
}

#[test]
fn object_search_takes_its_names_from_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let names = dir.path().join("names.txt");
    std::fs::write(&names, "# mine\nblue thermos\n\ngreen watering can\nyellow rubber duck\n").unwrap();
    let config = ApartmentConfig { goal_texts: names.to_str().unwrap().into(), ..tiny(Task::ObjectSearch) };
    let (_, goals) = config.generate(Task::ObjectSearch).unwrap();
    let texts: Vec<&str> = goals.iter().map(|g| g.text.as_str()).collect();
    assert_eq!(texts, ["blue thermos", "green watering can", "yellow rubber duck"]);
    let short = ApartmentConfig { objects: 3, goals: 3, ..config };
    std::fs::write(&names, "only one\n").unwrap();
    let error = short.generate(Task::ObjectSearch).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(error.contains("it names 1 products, but objects = 3"), "{error}");
}

#[test]
fn templates_files_are_read_and_their_mistakes_named() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("templates.txt");
    std::fs::write(&good, "# mine\nobject | where is the {object}? | on the {furniture}\n").unwrap();
    let templates = questions::templates(good.to_str().unwrap()).unwrap();
    assert_eq!(templates.len(), 1);
    let config =
        ApartmentConfig { goal_texts: good.to_str().unwrap().into(), goals: 3, ..tiny(Task::EmbodiedQa) };
    let (_, goals) = config.generate(Task::EmbodiedQa).unwrap();
    assert!(goals.iter().all(|g| g.text.starts_with("where is the ") && g.answer.as_ref().unwrap().starts_with("on the ")));

    for (content, expected) in [
        ("object | what? \n", "line 1: expected SCOPE | QUESTION | ANSWER"),
        (
            "thing | what is {object}? | {color}\n",
            "line 1: unknown scope 'thing' (accepted: object, pair, count, piece)",
        ),
        (
            "\ncount | how many {object}? | {count}\n",
            "line 2: no {object} in scope count (accepted: kinds, furniture, room, count)",
        ),
        ("# nothing\n", "it holds no template"),
    ] {
        let bad = dir.path().join("bad.txt");
        std::fs::write(&bad, content).unwrap();
        let error = questions::templates(bad.to_str().unwrap()).unwrap_err().to_string();
        assert!(error.contains(expected), "{error}");
    }
}

/// Several wordings of each product: goal g names product g mod the products, the first
/// wording is the name alone (the preset's goals), and every wording of a product has its
/// goal states.
#[test]
fn object_search_wordings_name_one_product_several_ways_and_share_its_goal_states() {
    let preset = ApartmentConfig::preset(Task::ObjectSearch, "small").unwrap();
    let (apartment, named) = preset.generate(Task::ObjectSearch).unwrap();
    let config = ApartmentConfig { goals: 24, wordings_per_object: 4, ..preset };
    let (_, worded) = config.generate(Task::ObjectSearch).unwrap();
    assert_eq!(worded.len(), 24);
    assert_eq!(worded[..6], named[..], "one wording is the preset's goals");
    let texts: HashSet<&str> = worded.iter().map(|g| g.text.as_str()).collect();
    assert_eq!(texts.len(), 24, "every goal text is its own");
    for (goal, text_goal) in worded.iter().enumerate() {
        let product = &apartment.layout.objects[goal % 6].product;
        assert!(text_goal.text.contains(product.name.as_ref()), "{} names {}", text_goal.text, product.name);
        assert_eq!(text_goal.states, named[goal % 6].states);
    }
    assert_eq!(worded[6].text, format!("find the {}", apartment.layout.objects[0].product.name));
}

#[test]
fn configurations_that_cannot_work_are_refused_with_the_accepted_range() {
    let cases: [(ApartmentConfig, Task, &str); 8] = [
        (
            ApartmentConfig {
                rooms: 6,
                room_cells: 30,
                image_height: 512,
                image_width: 512,
                ..tiny(Task::EmbodiedQa)
            },
            Task::EmbodiedQa,
            "the images of its up to 64800 states (rooms × room_cells² × 12 headings = 6 × 30² × 12) at 512x512 would take about 16.99 GB, more than the 4.29 GB a world may hold",
        ),
        (
            ApartmentConfig { rooms: 7, ..tiny(Task::ObjectSearch) },
            Task::ObjectSearch,
            "rooms = 7 cannot work: accepted 1 to 6",
        ),
        (
            ApartmentConfig { goals: 4, ..tiny(Task::ObjectSearch) },
            Task::ObjectSearch,
            "goals = 4 cannot work: accepted 1 to 3",
        ),
        (
            ApartmentConfig { goals: 500, ..tiny(Task::EmbodiedQa) },
            Task::EmbodiedQa,
            "questions can be answered somewhere, 500 asked for",
        ),
        (
            ApartmentConfig { objects: 40, ..tiny(Task::ObjectSearch) },
            Task::ObjectSearch,
            "objects = 40 cannot work: accepted 1 to 32",
        ),
        (
            ApartmentConfig { goals: 5, wordings_per_object: 2, ..tiny(Task::ObjectSearch) },
            Task::ObjectSearch,
            "goals = 5 cannot work: accepted multiples of wordings_per_object = 2 up to 6",
        ),
        (
            ApartmentConfig { wordings_per_object: 9, ..tiny(Task::ObjectSearch) },
            Task::ObjectSearch,
            "wordings_per_object = 9 cannot work: accepted 1 to 8",
        ),
        (
            ApartmentConfig { wordings_per_object: 2, ..tiny(Task::EmbodiedQa) },
            Task::EmbodiedQa,
            "wordings_per_object = 2 cannot work: accepted 1 for Embodied QA",
        ),
    ];
    for (config, task, expected) in cases {
        let error = config.generate(task).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(error.contains(expected), "expected '{expected}', got '{error}'");
    }
    let missing = ApartmentConfig { goal_texts: "no-such-file.txt".into(), ..tiny(Task::ObjectSearch) };
    let unreadable = missing.generate(Task::ObjectSearch).err();
    assert!(matches!(unreadable, Some(ConfigError::Unreadable { key: "goal_texts", .. })), "{unreadable:?}");
    let source = unreadable.as_ref().and_then(std::error::Error::source).map(|s| s.to_string());
    assert!(source.is_some_and(|s| s.contains("No such file")), "the I/O error is the source");
}

#[test]
fn the_shipped_vectors_cover_every_preset_and_are_the_goal_inputs() {
    let cache = goal_vectors::shipped().unwrap();
    for task in [Task::ObjectSearch, Task::EmbodiedQa] {
        for preset in PRESETS {
            let (_, goals) = ApartmentConfig::preset(task, preset).unwrap().generate(task).unwrap();
            for goal in &goals {
                assert!(
                    cache.vector(&goal.text).is_some(),
                    "{preset}: no shipped vector for {:?}",
                    goal.text
                );
            }
        }
    }
    let (_, goals, mdp) = world(&tiny(Task::EmbodiedQa), Task::EmbodiedQa);
    for (index, goal) in goals.iter().enumerate() {
        let InputRow::Vector(vector) = mdp.goal_input(GoalId(index as u32)) else { panic!("a vector goal") };
        assert_eq!(vector, cache.vector(&goal.text).unwrap());
        let norm: f32 = vector.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-5);
    }
}
