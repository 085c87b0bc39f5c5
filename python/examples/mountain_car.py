"""Gymnasium's own MountainCarContinuous-v0 learned on-line from Python on its own reward:
an ensemble of networks explores by optimism over what its members disagree on
(``LearnerConfig.optimism``), planned by CEM over an 80-step horizon; the settings of the
Rust example `mountain_car` (docs/control.md).

    python python/examples/mountain_car.py --out out/python_mountain_car

Writes ``episodes.csv`` (return, steps, whether the flag was reached, time per control
step), ``summary.json`` and, with matplotlib installed, ``return.png``; prints the summary
as its last line. Each seed is a resumable trial folder.
"""

import sys

import gymnasium as gym
import numpy as np

import nnddp
from _outputs import finish, pyplot, seed_args, write_csv

LEARNER = {
    "mean_propagation": True,
    "refit_every": 200,
    "project_angles": False,
    "optimism": {"beta": 2.0},
    "replan_every": 4,
}
PLANNER = {
    "cem": {
        "criterion": "Sum",
        "correlation": 0.95,
        "population": 64,
        "elites": 4,
        "max_iterations": 4,
        "initial_guesses": 2,
    }
}


def run_seed(seed, args):
    learner = nnddp.Learner(
        gym.make("MountainCarContinuous-v0"),
        nnddp.Reward.mountain_car_action(),
        arrival_reward=nnddp.Reward.mountain_car_goal(),
        horizon=80,
        model="ensemble",
        members=5,
        prior=1.0,
        hidden=[32, 32],
        model_params={"linear_ridge": None},
        learner=LEARNER,
        planner=PLANNER,
        seed=seed,
    )
    return learner.run(args.episodes, out=args.out / f"seed_{seed}")


def main():
    args = seed_args(__doc__, "out/python_mountain_car", 10, 10)
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        for r in run_seed(seed, args):
            steps = len(r["actions"])
            env_return = dict(r["outcome"])["env_return"]
            rows.append({"seed": seed, "episode": r["episode"], "return": env_return, "steps": steps,
                         # The action costs at most 0.1 × 999 < 100: a positive return is the flag.
                         "goal": env_return > 0.0,
                         "plan_ms_per_step": 1e3 * r["timings"]["plan"] / steps})
        mine = [x for x in rows if x["seed"] == seed]
        print(f"seed {seed}: returns {[round(x['return'], 1) for x in mine]}", file=sys.stderr, flush=True)
    write_csv(args.out / "episodes.csv", rows)
    seeds = sorted({r["seed"] for r in rows})
    late = lambda s: [r for r in rows if r["seed"] == s and r["episode"] >= args.episodes // 2]
    summary = {
        "env": "MountainCarContinuous-v0 (gymnasium)",
        "seeds": len(seeds),
        "reached_goal_within_episodes": sum(any(r["goal"] for r in rows if r["seed"] == s) for s in seeds),
        "late_return_mean": float(np.mean([np.mean([r["return"] for r in late(s)]) for s in seeds])),
        "late_episodes": [args.episodes // 2, args.episodes - 1],
        "plan_ms_per_step_median": float(np.median([r["plan_ms_per_step"] for r in rows if r["episode"] > 0])),
    }
    plt = pyplot()
    if plt is not None:
        fig, ax = plt.subplots(figsize=(6, 4))
        for s in seeds:
            ax.plot([r["return"] for r in rows if r["seed"] == s], color="0.7", lw=0.8)
        ax.axhline(90, color="C3", ls="--", lw=1, label="Gymnasium's 'solved' (90)")
        ax.set(xlabel="episode", ylabel="return", title="MountainCarContinuous-v0 from Python")
        ax.legend()
        fig.savefig(args.out / "return.png", dpi=120, bbox_inches="tight")
    finish(args.out, summary)


if __name__ == "__main__":
    main()
