"""The study's own scripts: study/run.sh runs its sweeps --jobs at a time, one run each, and stops
starting them after one fails; study/machine_hours.py sums the finished runs' wall times;
study/fig5_pairs.py and study/extras_pairs.py read Fig. 5 and the extras at the plan's seeds;
study/goals_trend.py reads the second edition's goals per goal state;
study/random_policy.py asks `pigoal env check` for the random policy's success in the extras' worlds.
run.sh and random_policy.py run against stand-ins for pigoal that log their calls, so nothing under
study/ is written."""

import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import unittest
from pathlib import Path
from unittest import mock

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "study"))

from extras_pairs import cell, held_out_success, runs, scores  # noqa: E402
from fig5_pairs import EDITIONS, arguments, arms  # noqa: E402
from finished_runs import improvement, success, train_success  # noqa: E402
import goals_trend  # noqa: E402
from machine_hours import PARTS, SECOND_PARTS, tally  # noqa: E402
from random_policy import table  # noqa: E402
from tuning_scores import choose  # noqa: E402

# Logs "start OUT JOBS THREADS SEEDS" and "end OUT" with a clock and holds each sweep a moment; the
# sweep whose --out contains $FAIL_ON fails at once (exit 3).
FAKE_PIGOAL = textwrap.dedent(
    """\
    #!/usr/bin/env bash
    out=$(echo "$@" | grep -o -- '--out [^ ]*' | cut -d' ' -f2)
    jobs=$(echo "$@" | grep -o -- '--jobs [0-9]*' | cut -d' ' -f2)
    seeds=$(echo "$@" | grep -o -- '--seeds [^ ]*' | cut -d' ' -f2)
    echo "$(date +%s.%N) start $out $jobs ${RAYON_NUM_THREADS:-unset} $seeds" >> "$LOG"
    if [ -n "${FAIL_ON:-}" ] && [[ $out == *"$FAIL_ON"* ]]; then exit 3; fi
    sleep 0.3
    echo "$(date +%s.%N) end $out" >> "$LOG"
    """
)


class RunShPool(unittest.TestCase):
    def run_stage(self, *flags, fail_on="", stage="figures", tuned=None):
        with tempfile.TemporaryDirectory() as tmp:
            fake, log = Path(tmp) / "pigoal", Path(tmp) / "log"
            fake.write_text(FAKE_PIGOAL)
            fake.chmod(0o755)
            env = dict(os.environ, PIGOAL=str(fake), LOG=str(log), FAIL_ON=fail_on)
            if tuned is not None:
                env["TUNED"] = str(tuned)
            done = subprocess.run(
                ["bash", str(ROOT / "study/run.sh"), stage, *flags], env=env, capture_output=True, text=True
            )
            events = [line.split() for line in log.read_text().splitlines()] if log.exists() else []
            return done, events

    def test_runs_jobs_sweeps_at_a_time_with_one_run_each(self):
        done, events = self.run_stage("--jobs", "2")
        self.assertEqual(done.returncode, 0, done.stderr)
        starts = [e for e in events if e[1] == "start"]
        # Two benchmarks × (the β sweep and four variants), the β sweep first on each.
        self.assertEqual(len(starts), 10)
        self.assertTrue(starts[0][2].endswith("object-manipulation-pi-goal-beta"))
        self.assertEqual({(e[3], e[4]) for e in starts}, {("1", "1")})
        running = most = 0
        for event in sorted(events, key=lambda e: float(e[0])):
            running += 1 if event[1] == "start" else -1
            most = max(most, running)
        self.assertEqual(most, 2)

    def test_tier_2_seeds_3_to_9_run_the_same_sweeps_beside_seeds_0_to_2(self):
        _, first = self.run_stage("--jobs", "2")
        done, rest = self.run_stage("--jobs", "2", stage="figures-seeds-3-9")
        self.assertEqual(done.returncode, 0, done.stderr)
        starts = [e for e in rest if e[1] == "start"]
        self.assertEqual({e[5] for e in starts}, {"3..10"})
        self.assertEqual({e[5] for e in first if e[1] == "start"}, {"0..3"})
        self.assertEqual(
            sorted(e[2] for e in starts), sorted(e[2] + "-seeds-3-9" for e in first if e[1] == "start")
        )

    def test_a_failed_sweep_stops_the_stage(self):
        done, events = self.run_stage("--jobs", "1", fail_on="object-manipulation-pi-goal-shared")
        self.assertEqual(done.returncode, 1)
        self.assertIn("a sweep failed", done.stderr)
        started = [e[2] for e in events if e[1] == "start"]
        # At one sweep at a time, none starts after the failed one.
        self.assertTrue(started[-1].endswith("object-manipulation-pi-goal-shared"), started)

    def test_a_failed_sweep_fails_the_stage_whenever_it_ends(self):
        for failing in ("object-manipulation-pi-goal-beta", "embodied-qa-pi-goal-no-infomax"):
            done, events = self.run_stage("--jobs", "2", fail_on=failing)
            self.assertEqual(done.returncode, 1, failing)
            if failing.startswith("object"):
                # None started after it: at most the one started beside it, which a loaded
                # machine may not reach before the failed sweep has ended.
                self.assertIn(len([e for e in events if e[1] == "start"]), (1, 2))

    def test_dry_run_runs_each_sweep_at_once_at_the_stage_jobs(self):
        done, events = self.run_stage("--jobs=3", "--dry-run")
        self.assertEqual(done.returncode, 0, done.stderr)
        self.assertEqual({(e[3], e[4]) for e in events if e[1] == "start"}, {("3", "unset")})

    def test_the_second_editions_tuning_runs_seven_arms_on_two_tuning_seeds(self):
        done, events = self.run_stage("--jobs", "2", stage="tune-2")
        self.assertEqual(done.returncode, 0, done.stderr)
        starts = [e for e in events if e[1] == "start"]
        # Seven arms × two benchmarks, each sweep under study/second/, on seeds 100 and 101.
        self.assertEqual(len(starts), 14)
        self.assertTrue(all(e[2].startswith("study/second/tuning/") for e in starts), starts)
        self.assertIn("study/second/tuning/object-search-pi-goal-joint", {e[2] for e in starts})
        self.assertEqual({e[5] for e in starts}, {"100..102"})

    def test_the_second_editions_figures_run_tier_2s_sweeps_under_study_second(self):
        _, first = self.run_stage("--jobs", "2")
        for stage, seeds, suffix in (("figures-2", "0..3", ""), ("figures-2-seeds-3-9", "3..10", "-seeds-3-9")):
            done, events = self.run_stage("--jobs", "2", stage=stage)
            self.assertEqual(done.returncode, 0, done.stderr)
            starts = [e for e in events if e[1] == "start"]
            self.assertEqual({e[5] for e in starts}, {seeds})
            expected = [e[2].replace("study/figures/", "study/second/figures/") + suffix for e in first if e[1] == "start"]
            self.assertEqual(sorted(e[2] for e in starts), sorted(expected))

    def test_the_second_editions_table_i_needs_its_own_tuning(self):
        with tempfile.TemporaryDirectory() as tmp:
            done, events = self.run_stage(stage="table1-2", tuned=Path(tmp) / "absent.tsv")
        self.assertEqual(done.returncode, 2)
        self.assertIn("no tuned setting of dqn", done.stderr)
        self.assertEqual(events, [])

    def test_bad_jobs_is_a_one_line_error(self):
        done, events = self.run_stage("--jobs", "two")
        self.assertEqual(done.returncode, 2)
        self.assertEqual(done.stderr.strip().count("\n"), 0)
        self.assertIn("--jobs 'two'", done.stderr)
        self.assertEqual(events, [])


class TuningScores(unittest.TestCase):
    def test_the_best_configuration_needs_every_benchmark_and_tuning_seed(self):
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)

            def run(benchmark, configuration, seed, last_three):
                folder = root / f"{benchmark}-dqn" / "runs" / f"{benchmark}-small-dqn-{configuration}-s{seed}"
                folder.mkdir(parents=True)
                (folder / "status.json").write_text(json.dumps({"state": "finished"}))
                rows = ["env_steps,eval_success_rate", "1000,0.9"] + [f"{2000 + i},{v}" for i, v in enumerate(last_three)]
                (folder / "metrics.csv").write_text("\n".join(rows) + "\n")

            low, high = "learning_rate=0.0001-target_update_interval=500", "learning_rate=0.001-target_update_interval=500"
            for benchmark in ("object-manipulation", "object-search"):
                for seed, score in ((100, 0.2), (101, 0.4)):
                    run(benchmark, low, seed, [score] * 3)
            # The higher learning rate scores more, but lacks seed 101 on Object Search.
            for benchmark, seeds in (("object-manipulation", (100, 101)), ("object-search", (100,))):
                for seed in seeds:
                    run(benchmark, high, seed, [0.6, 0.9, 0.9])
            scores, seeds, best = choose(root)
        self.assertEqual(seeds, {100, 101})
        # Four runs, 0.2, 0.2, 0.4, 0.4: the IQM is the mean of the middle two.
        self.assertEqual(best["dqn"][0], ("dqn", low))
        self.assertAlmostEqual(best["dqn"][1], 0.3)
        self.assertEqual(len(scores[("dqn", high)]), 3)


class MachineHours(unittest.TestCase):
    def test_sums_finished_runs_by_part(self):
        with tempfile.TemporaryDirectory() as tmp:
            study = Path(tmp)

            def run(part, sweep, name, seconds, state="finished"):
                """A run of 2000 steps in two logged intervals of `seconds` / 2 each, resumed in
                between a day later (its wall clock from start to finish counts the day)."""
                folder = study / part / sweep / "runs" / name
                folder.mkdir(parents=True)
                (folder / "provenance.json").write_text(json.dumps({"started": 1000}))
                finished = 1000 + seconds + 86400
                (folder / "status.json").write_text(json.dumps({"state": state, "updated": finished}))
                sps = 1000 / (seconds / 2)
                (folder / "metrics.csv").write_text(f"env_steps,sps,eval_success_rate\n1000,{sps},\n2000,{sps},0.5\n")

            run("table1", "om-dqn", "s0", 3600)
            run("table1", "om-dqn", "s1", 1800)
            run("table1", "om-dqn", "s2", 900, state="running")
            run("figures", "om-beta", "s0", 7200)
            run("fig4", "om", "s0", 60)  # not a part of the study's machine time
            run("second/pretrain", "om-pi-goal", "s0", 1800)  # the second edition's, counted apart
            runs, hours = tally(study, PARTS)
            self.assertEqual(dict(runs), {"table1": 2, "figures": 1})
            self.assertEqual(dict(hours), {"table1": 1.5, "figures": 2.0})
            runs, hours = tally(study / "second", SECOND_PARTS)
            self.assertEqual((dict(runs), dict(hours)), ({"pretrain": 1}, {"pretrain": 0.5}))


class PruneCheckpoints(unittest.TestCase):
    def test_only_finished_second_edition_runs_lose_their_checkpoints(self):
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            (root / "study").mkdir()
            script = root / "study" / "prune-checkpoints.sh"
            script.write_text((ROOT / "study" / "prune-checkpoints.sh").read_text())

            def run(part, state):
                folder = root / part / "runs" / "r"
                (folder / "checkpoints").mkdir(parents=True)
                (folder / "status.json").write_text(json.dumps({"state": state}))
                return folder / "checkpoints"

            finished = run("study/second/goals/om-dqn", "finished")
            running = run("study/second/goals/om-rad", "running")
            first_edition = run("study/table1/om-dqn", "finished")
            done = subprocess.run(["bash", str(script)], capture_output=True, text=True)
            self.assertEqual(done.returncode, 0, done.stderr)
            self.assertIn("1 finished runs", done.stdout)
            self.assertEqual((finished.exists(), running.exists(), first_edition.exists()), (False, True, True))


class GoalsTrend(unittest.TestCase):
    def test_improvement_counts_pairs_and_half_ties_as_the_pairwise_count_does(self):
        for xs, ys in [([0.9, 0.5], [0.5]), ([0.1], [0.2, 0.3]), ([0.3, 0.3, 0.7], [0.3, 0.5, 0.7, 0.1])]:
            self.assertAlmostEqual(goals_trend.improvement(xs, ys), improvement(xs, ys))

    def test_the_interval_holds_the_estimate_and_is_a_point_when_the_arms_never_overlap(self):
        import random

        low, high = goals_trend.interval([0.9, 0.6, 0.8, 0.7], [0.5, 0.7, 0.6, 0.4], random.Random(0))
        self.assertLessEqual(low, goals_trend.improvement([0.9, 0.6, 0.8, 0.7], [0.5, 0.7, 0.6, 0.4]))
        self.assertGreaterEqual(high, 0.9)
        self.assertEqual(goals_trend.interval([0.9, 0.8], [0.1, 0.2], random.Random(0)), (1.0, 1.0))

    def test_one_goal_per_goal_state_is_table_is_runs_and_the_others_the_goals_sweeps(self):
        with tempfile.TemporaryDirectory() as tmp, mock.patch.object(goals_trend, "SECOND", Path(tmp)):
            write_run(Path(tmp), "table1/object-search-dqn", "object-search-small-dqn", 0, 0.5)
            write_run(Path(tmp), "goals/os-goals24-dqn", "object-search-small-dqn", 1, 0.75)
            write_run(Path(tmp), "goals/os-goals24-dqn", "object-search-small-dqn", 2, 0.75, state="running")
            self.assertEqual([r.name for r in goals_trend.runs("object-search", None, "dqn")], ["object-search-small-dqn-s0"])
            self.assertEqual([r.name for r in goals_trend.runs("object-search", "os-goals24", "dqn")], ["object-search-small-dqn-s1"])


def write_run(study, sweep, name, seed, rate, state="finished", held_out_rate=0.0):
    """A run folder with a status and one evaluation at step 100 on the training and held-out goals."""
    folder = study / sweep / "runs" / f"{name}-s{seed}"
    folder.mkdir(parents=True)
    (folder / "status.json").write_text(json.dumps({"state": state}))
    row = {"env_steps": 100, "pool": "train", "episodes": 4, "successes": int(rate * 4)}
    held_out = dict(row, pool="held-out", successes=int(held_out_rate * 4))
    (folder / "evaluations.jsonl").write_text(json.dumps(row) + "\n" + json.dumps(held_out) + "\n")


class Fig5Pairs(unittest.TestCase):
    def test_improvement_counts_pairs_and_half_ties(self):
        self.assertEqual(improvement([0.9, 0.5], [0.5]), 0.75)
        self.assertEqual(improvement([0.1], [0.2, 0.3]), 0.0)

    def test_arms_take_seeds_0_to_2_of_finished_runs_and_the_tuned_beta_from_table1(self):
        with tempfile.TemporaryDirectory() as tmp:
            study = Path(tmp)

            def run(sweep, name, seed, rate, state="finished"):
                write_run(study, sweep, name, seed, rate, state)

            for seed in range(4):  # seed 3 is not one of the plan's
                run("table1/om-pi-goal", "om-small-pi-goal", seed, 0.75)
            run("figures/om-pi-goal-no-infomin", "om-small-pi-goal-no-infomin", 0, 1.0)
            run("figures/om-pi-goal-beta", "om-small-pi-goal-beta=0.1", 0, 0.25)
            run("figures/om-pi-goal-beta", "om-small-pi-goal-beta=0.1", 1, 0.5, state="running")
            found = arms(study, "om", "0.001")
            self.assertEqual(list(found), ["0", "0.001", "0.1"])
            self.assertEqual([r.name for r in found["0.001"]], [f"om-small-pi-goal-s{s}" for s in range(3)])
            self.assertEqual(len(found["0.1"]), 1)
            self.assertEqual(success(found["0"][0], 100), 1.0)
            self.assertIsNone(success(found["0"][0], 200))
            # Every Tier 2 seed: the figures' seeds 3-9 come from their own folders.
            run("figures/om-pi-goal-beta-seeds-3-9", "om-small-pi-goal-beta=0.1", 3, 0.5)
            every = arms(study, "om", "0.001", range(10))
            self.assertEqual([r.parent.parent.name for r in every["0.1"]], ["om-pi-goal-beta", "om-pi-goal-beta-seeds-3-9"])
            self.assertEqual(len(every["0.001"]), 4)

    def test_arguments_choose_the_seeds_and_the_edition_and_refuse_what_they_do_not_know(self):
        self.assertEqual(arguments(["embodied-qa"]), ("embodied-qa", "0-2", "first"))
        self.assertEqual(
            arguments(["embodied-qa", "--edition", "second", "--seeds", "0-9"]), ("embodied-qa", "0-9", "second")
        )
        self.assertEqual(EDITIONS["second"], EDITIONS["first"] / "second")
        for bad, says in [
            (["atari"], "unknown benchmark 'atari'"),
            (["embodied-qa", "--edition", "third"], "--edition 'third' is not accepted (accepted: first, second)"),
            (["embodied-qa", "--seeds"], "'--seeds' is not understood"),
        ]:
            with self.assertRaises(ValueError) as raised:
                arguments(bad)
            self.assertIn(says, str(raised.exception))


class ExtrasPairs(unittest.TestCase):
    def test_table1_stands_for_the_middle_count_and_held_out_reads_its_own_pool(self):
        with tempfile.TemporaryDirectory() as tmp:
            study = Path(tmp)
            om = "object-manipulation"
            for seed in range(4):  # seed 3 is not one of the plan's
                write_run(study, f"table1/{om}-dqn", f"{om}-small-dqn", seed, 0.5)
            write_run(study, "extras/om-goals96-dqn", f"{om}-small-dqn", 0, 0.25)
            write_run(study, "extras/om-goals96-dqn", f"{om}-small-dqn", 1, 1.0, state="running")
            write_run(study, "extras/om-heldout-dqn", f"{om}-small-dqn", 0, 1.0, held_out_rate=0.25)
            self.assertEqual(len(runs(study, om, None, "dqn")), 3)
            goals96 = runs(study, om, "goals96", "dqn")
            self.assertEqual(scores(goals96, 100), [0.25])
            self.assertEqual(scores(goals96, 200), [])
            held_out = runs(study, om, "heldout", "dqn")
            self.assertEqual((scores(held_out, 100, held_out_success), scores(held_out, 100)), ([0.25], [1.0]))
            self.assertEqual(runs(study, om, "goals384", "dqn"), [])

    def test_training_success_is_metrics_csv_row_at_the_step(self):
        with tempfile.TemporaryDirectory() as tmp:
            run = Path(tmp)
            (run / "metrics.csv").write_text(
                "env_steps,episodes,train_success_rate,eval_success_rate\n100,5,0.25,\n200,9,0.75,0.5\n300,12,,\n"
            )
            self.assertEqual([train_success(run, step) for step in (100, 200, 300, 400)], [0.25, 0.75, None, None])
            self.assertEqual(scores([run, run], 200, train_success), [0.75, 0.75])

    def test_a_cell_short_of_three_seeds_says_how_many(self):
        self.assertEqual(cell([0.5]), "0.500 (1 seed)")
        self.assertEqual(cell([0.5, 0.7]), "0.600 ± 0.141 (2 seeds)")
        self.assertEqual(cell([0.5, 0.5, 0.5]), "0.500 ± 0.000")
        self.assertEqual(cell([]), "–")


# Logs its arguments and prints env check's random-policy line, a held-out figure when it is asked
# for held-out goals.
FAKE_ENV_CHECK = textwrap.dedent(
    """\
    #!/usr/bin/env bash
    echo "$@" >> "$LOG"
    held=-; [[ "$*" == *held_out_goals=6* ]] && held=0.2500
    echo "  random policy success rate (exact, absorbing Markov chain): train 0.1728, held-out $held"
    """
)


class RandomPolicy(unittest.TestCase):
    def test_asks_env_check_for_each_world_a_finished_run_describes(self):
        om = "object-manipulation"
        world = '[env]\nenv = "object-manipulation"\ngoals = {goals}\nheld_out_goals = {held}\ngoal_texts = ""\n'
        with tempfile.TemporaryDirectory() as tmp:
            study, fake, log = Path(tmp) / "study", Path(tmp) / "pigoal", Path(tmp) / "log"
            fake.write_text(FAKE_ENV_CHECK)
            fake.chmod(0o755)
            for sweep, goals, held, state in [
                (f"table1/{om}-pi-goal", 24, 0, "finished"),
                ("extras/om-goals96-pi-goal", 96, 0, "running"),  # no finished run: no row
                ("extras/om-heldout-pi-goal", 24, 6, "finished"),
            ]:
                write_run(study, sweep, f"{om}-small-pi-goal", 0, 1.0, state=state)
                config = study / sweep / "runs" / f"{om}-small-pi-goal-s0" / "config.toml"
                config.write_text(world.format(goals=goals, held=held))
            printed = io.StringIO()
            with mock.patch.dict(os.environ, LOG=str(log)), contextlib.redirect_stdout(printed):
                table(study, str(fake))
            calls = log.read_text().splitlines()
            self.assertEqual(
                calls,
                [
                    f"env check --env {om} --preset small --set goals=24 --set held_out_goals=0",
                    f"env check --env {om} --preset small --set goals=24 --set held_out_goals=6",
                ],
            )
            rows = [line for line in printed.getvalue().splitlines() if line.startswith("| Object")]
            self.assertEqual(
                rows,
                [
                    "| Object Manipulation | 24 goals (Table I) | 24 + 0 | 0.173 | – |",
                    "| Object Manipulation | held-out goals | 18 + 6 | 0.173 | 0.250 |",
                ],
            )


if __name__ == "__main__":
    unittest.main()
