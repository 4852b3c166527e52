//! World-side checks of a benchmark: is every goal reachable in time, how hard is it for a
//! random policy, and can the agent tell states apart by what it sees?
//!
//! These read the goal space ([`GoalMdp`]) and are for people checking a benchmark, never for
//! agents.

use std::borrow::Cow;
use std::collections::HashMap;

use crate::env::{GoalId, GoalPool, InputRow};
use crate::tabular::GoalMdp;

/// Steps to the nearest goal state from every state, by breadth-first search backwards from
/// the goal states; `None` where no goal state can be reached.
pub fn distances_to_goal(mdp: &GoalMdp, predecessors: &Predecessors, goal: GoalId) -> Vec<Option<u32>> {
    let mut distance = vec![None; mdp.num_states()];
    let mut frontier: std::collections::VecDeque<u32> = mdp.goal_states(goal).iter().copied().collect();
    for &state in &frontier {
        distance[state as usize] = Some(0);
    }
    while let Some(state) = frontier.pop_front() {
        let next = distance[state as usize].map(|d| d + 1);
        for &previous in predecessors.of(state) {
            if distance[previous as usize].is_none() {
                distance[previous as usize] = next;
                frontier.push_back(previous);
            }
        }
    }
    distance
}

/// For every pair of goals, how far apart their goal states are: the fewest steps from a goal
/// state of one to a goal state of the other, averaged over both directions (`u32::MAX` where
/// neither reaches the other). For grouping goals whose goal states are close.
pub fn goal_distances(mdp: &GoalMdp) -> Vec<Vec<u32>> {
    let predecessors = Predecessors::new(mdp);
    let goals: Vec<GoalId> = mdp.all_goals().collect();
    let to: Vec<Vec<Option<u32>>> = goals.iter().map(|&g| distances_to_goal(mdp, &predecessors, g)).collect();
    let one_way = |from: GoalId, to_goal: usize| {
        mdp.goal_states(from).iter().filter_map(|&s| to[to_goal][s as usize]).min()
    };
    goals
        .iter()
        .map(|&a| {
            goals
                .iter()
                .map(|&b| match (one_way(a, b.index()), one_way(b, a.index())) {
                    (Some(x), Some(y)) => (x + y).div_ceil(2),
                    (Some(x), None) | (None, Some(x)) => x,
                    (None, None) => u32::MAX,
                })
                .collect()
        })
        .collect()
}

/// The transition graph reversed: for each state, the states that lead to it by one action.
pub struct Predecessors {
    offsets: Vec<usize>,
    states: Vec<u32>,
}

impl Predecessors {
    pub fn new(mdp: &GoalMdp) -> Self {
        let n = mdp.num_states() as u32;
        let actions = mdp.spec().num_actions;
        let edges = || (0..n).flat_map(move |s| (0..actions).map(move |a| (s, mdp.next_state(s, a))));
        let mut offsets = vec![0; n as usize + 1];
        for (_, next) in edges() {
            offsets[next as usize + 1] += 1;
        }
        for i in 0..n as usize {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut states = vec![0; offsets[n as usize]];
        for (state, next) in edges() {
            states[fill[next as usize]] = state;
            fill[next as usize] += 1;
        }
        Self { offsets, states }
    }

    pub fn of(&self, state: u32) -> &[u32] {
        &self.states[self.offsets[state as usize]..self.offsets[state as usize + 1]]
    }
}

/// Shortest paths from every start to every goal (training and held-out).
#[derive(Clone, Debug, PartialEq)]
pub struct Reachability {
    /// `histogram[d]`: how many (goal, start) pairs are `d` steps apart.
    pub histogram: Vec<usize>,
    /// (goal, start) pairs with no path at all.
    pub unreachable: usize,
    /// (goal, start) pairs whose shortest path is longer than T.
    pub beyond_limit: usize,
    /// One such pair, for the error message.
    pub example: Option<(GoalId, u32)>,
}

impl Reachability {
    pub fn all_within_limit(&self) -> bool {
        self.unreachable == 0 && self.beyond_limit == 0
    }

    pub fn mean(&self) -> f64 {
        let pairs: usize = self.histogram.iter().sum();
        let total: usize = self.histogram.iter().enumerate().map(|(d, n)| d * n).sum();
        total as f64 / pairs as f64
    }
}

pub fn reachability(mdp: &GoalMdp) -> Reachability {
    let predecessors = Predecessors::new(mdp);
    let limit = mdp.spec().max_steps;
    let mut report = Reachability { histogram: Vec::new(), unreachable: 0, beyond_limit: 0, example: None };
    for goal in mdp.all_goals() {
        for (start, distance) in distances_to_goal(mdp, &predecessors, goal).into_iter().enumerate() {
            let start = start as u32;
            if mdp.goal_holds(goal, start) {
                continue;
            }
            match distance {
                None => report.unreachable += 1,
                Some(d) => {
                    let d = d as usize;
                    if report.histogram.len() <= d {
                        report.histogram.resize(d + 1, 0);
                    }
                    report.histogram[d] += 1;
                    if d > limit {
                        report.beyond_limit += 1;
                    }
                }
            }
            if distance.is_none_or(|d| d as usize > limit) {
                report.example.get_or_insert((goal, start));
            }
        }
    }
    report
}

/// The exact success rate of the uniformly random policy on the goals of `pool`: goals
/// uniform, starts uniform over each goal's non-goal states, T steps, computed by dynamic
/// programming on the absorbing Markov chain (goal states absorbing).
pub fn random_policy_success(mdp: &GoalMdp, pool: GoalPool) -> f64 {
    let goals = mdp.goals(pool);
    let n = mdp.num_states();
    let actions = mdp.spec().num_actions;
    let mut total = 0.0;
    let (mut within, mut next) = (vec![0.0f64; n], vec![0.0f64; n]);
    for &goal in goals {
        // within[s]: probability of reaching a goal state within k steps from s.
        for (s, p) in within.iter_mut().enumerate() {
            *p = if mdp.goal_holds(goal, s as u32) { 1.0 } else { 0.0 };
        }
        for _ in 0..mdp.spec().max_steps {
            for (s, p) in next.iter_mut().enumerate() {
                let s = s as u32;
                *p = if mdp.goal_holds(goal, s) {
                    1.0
                } else {
                    (0..actions).map(|a| within[mdp.next_state(s, a) as usize]).sum::<f64>() / actions as f64
                };
            }
            std::mem::swap(&mut within, &mut next);
        }
        let starts = n - mdp.goal_states(goal).len();
        let success: f64 =
            (0..n as u32).filter(|&s| !mdp.goal_holds(goal, s)).map(|s| within[s as usize]).sum();
        total += success / starts as f64;
    }
    total / goals.len() as f64
}

/// How many goal states the goals have, and whether goals share them.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalStates {
    pub min: usize,
    pub mean: f64,
    pub max: usize,
    /// Goals with at least one goal state that is also another goal's.
    pub goals_sharing: usize,
}

pub fn goal_states(mdp: &GoalMdp) -> GoalStates {
    let counts: Vec<usize> = mdp.all_goals().map(|g| mdp.goal_states(g).len()).collect();
    let mut owners = vec![0u32; mdp.num_states()];
    for goal in mdp.all_goals() {
        for &s in mdp.goal_states(goal) {
            owners[s as usize] += 1;
        }
    }
    let goals_sharing =
        mdp.all_goals().filter(|&g| mdp.goal_states(g).iter().any(|&s| owners[s as usize] > 1)).count();
    GoalStates {
        min: counts.iter().copied().min().unwrap_or(0),
        mean: counts.iter().sum::<usize>() as f64 / counts.len() as f64,
        max: counts.iter().copied().max().unwrap_or(0),
        goals_sharing,
    }
}

/// Perceptual aliasing: states the agent cannot tell apart by their observation.
#[derive(Clone, Debug, PartialEq)]
pub struct Aliasing {
    /// Number of distinct observations; equal to the number of states when none alias.
    pub distinct_observations: usize,
    /// States whose observation is identical to another state's.
    pub aliased_states: usize,
    /// Goals with a goal state that looks exactly like one of that goal's non-goal states.
    pub goals_with_lookalike: usize,
}

pub fn aliasing(mdp: &GoalMdp) -> Aliasing {
    let mut groups: HashMap<Cow<'_, [u8]>, Vec<u32>> = HashMap::new();
    for state in 0..mdp.num_states() as u32 {
        groups.entry(observation_bits(mdp, state)).or_default().push(state);
    }
    let aliased_states = groups.values().filter(|g| g.len() > 1).map(Vec::len).sum();
    let goals_with_lookalike = mdp
        .all_goals()
        .filter(|&goal| {
            mdp.goal_states(goal)
                .iter()
                .any(|&s| groups[&observation_bits(mdp, s)].iter().any(|&twin| !mdp.goal_holds(goal, twin)))
        })
        .count();
    Aliasing { distinct_observations: groups.len(), aliased_states, goals_with_lookalike }
}

/// The observation of `state` as bytes, so that equal observations (to the bit) compare equal.
fn observation_bits(mdp: &GoalMdp, state: u32) -> Cow<'_, [u8]> {
    match mdp.observation(state) {
        InputRow::Image(pixels) => Cow::Borrowed(pixels),
        InputRow::Vector(values) => Cow::Owned(values.iter().flat_map(|v| v.to_le_bytes()).collect()),
    }
}

#[cfg(test)]
mod tests {
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::env::{EpisodeRng, GoalEnv};
    use crate::tabular::corridor;
    use crate::tabular_env::TabularEnv;

    #[test]
    fn shortest_paths_in_a_corridor() {
        let world = corridor(5, &[0], 3, &[]);
        let reach = reachability(&world);
        assert_eq!(reach.histogram, vec![0, 1, 1, 1, 1]);
        assert_eq!((reach.unreachable, reach.beyond_limit), (0, 1));
        assert_eq!(reach.example, Some((GoalId(0), 4)));
        assert!(!reach.all_within_limit());
        assert_eq!(reach.mean(), 2.5);
    }

    #[test]
    fn a_goal_behind_a_one_way_door_is_unreachable() {
        // Action 0 moves right, action 1 moves left except out of state 2: 2 → 1 is closed.
        let world = GoalMdp::new(crate::MdpParts {
            name: "door".into(),
            spec: *corridor(4, &[1], 10, &[]).spec(),
            layout_seed: 0,
            observations: crate::InputRows::Images(vec![0, 1, 2, 3]),
            transitions: vec![1, 0, 2, 0, 3, 2, 3, 2],
            goal_inputs: crate::InputRows::Vectors(vec![1.0]),
            goal_states: vec![vec![1]],
            goal_labels: vec!["at 1".into()],
            state_labels: (0..4).map(|s| s.to_string()).collect(),
            held_out: vec![],
        })
        .unwrap();
        let reach = reachability(&world);
        assert_eq!(reach.unreachable, 2);
        assert_eq!(reach.example, Some((GoalId(0), 2)));
    }

    #[test]
    fn random_policy_success_by_hand() {
        // Corridor 0-1-2, goal at 2, T = 2. From 1: right reaches 2 (1/2); left leads to 0,
        // two steps away with one left. From 0: right, right (1/4). Mean over {0, 1}: 3/8.
        let world = corridor(3, &[2], 2, &[]);
        assert!((random_policy_success(&world, GoalPool::Train) - 0.375).abs() < 1e-12);
    }

    #[test]
    fn exact_random_policy_success_matches_simulation() {
        let world = crate::EnvConfig::preset("object-manipulation", "tiny").unwrap().build().unwrap();
        let exact = random_policy_success(&world, GoalPool::Train);
        let mut env = TabularEnv::new(world.clone(), GoalPool::Train).unwrap();
        let mut rng = EpisodeRng::seed_from_u64(0);
        let episodes = 40_000;
        let successes = (0..episodes)
            .filter(|_| {
                env.reset(&mut rng);
                loop {
                    let outcome = env.step(rng.random_range(0..6));
                    if outcome.done() {
                        break outcome.reached;
                    }
                }
            })
            .count();
        let simulated = successes as f64 / episodes as f64;
        // Three standard errors of a binomial estimate at p ≈ 0.19 over 40k episodes ≈ 0.006.
        assert!((exact - simulated).abs() < 0.006, "exact {exact}, simulated {simulated}");
    }

    #[test]
    fn identical_observations_are_counted_as_aliasing() {
        let world = GoalMdp::new(crate::MdpParts {
            name: "twins".into(),
            // Vector observations alias as images do: equal to the bit.
            spec: crate::EnvSpec {
                observation: crate::InputForm::Vector { dim: 1 },
                ..*corridor(3, &[0], 5, &[]).spec()
            },
            layout_seed: 0,
            observations: crate::InputRows::Vectors(vec![0.7, 0.7, 0.9]),
            transitions: vec![1, 0, 2, 0, 2, 1],
            goal_inputs: crate::InputRows::Vectors(vec![0.0, 2.0]),
            goal_states: vec![vec![0], vec![2]],
            goal_labels: vec!["a".into(), "c".into()],
            state_labels: vec!["a".into(), "b".into(), "c".into()],
            held_out: vec![],
        })
        .unwrap();
        assert_eq!(
            aliasing(&world),
            Aliasing { distinct_observations: 2, aliased_states: 2, goals_with_lookalike: 1 }
        );
    }
}
