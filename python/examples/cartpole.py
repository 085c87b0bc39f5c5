"""The cart-pole swing-up (``nnddp/CartPoleSwingUp-v0``) learned on-line from Python: the
library's networks on the model's means, CEM refined by iLQR over a 15-step horizon, the
settings of the Rust example `cartpole` (docs/control.md).

    python python/examples/cartpole.py --out out/python_cartpole

Writes ``episodes.csv`` (cost, whether the pole was held upright over the last second,
time per control step), ``summary.json`` and, with matplotlib installed, ``cost.png``;
prints the summary as its last line. Each seed is a resumable trial folder.
"""

import math
import sys

import gymnasium as gym
import numpy as np

import nnddp
from _outputs import finish, pyplot, seed_args, write_csv

LEARNER = {"mean_propagation": True, "random_episodes": 3}
PLANNER = {
    "refined": {
        "first": {"cem": {"population": 24, "elites": 4, "max_iterations": 4, "initial_guesses": 3}},
        "then": {"ilqr": {"max_iterations": 10, "initial_guesses": 1}},
    }
}
#: The pole counts as upright below this angle (rad), over the last second (10 steps).
UPRIGHT, LAST_STEPS, EPISODE_STEPS = 0.2, 10, 40
#: The late episodes are the last five, as in the Rust example.
LATE = 5


def held(record):
    """Whether the pole was upright at each of the episode's last 10 states, the cart on
    the track to the end (the Rust task's ``held`` outcome)."""
    states = record["states"]
    if len(record["actions"]) < EPISODE_STEPS:
        return False
    return all(abs(math.atan2(s[3], s[2])) < UPRIGHT for s in states[-LAST_STEPS:])


def run_seed(seed, args):
    step, terminal = nnddp.Reward.cartpole_swingup()
    learner = nnddp.Learner(
        gym.make("nnddp/CartPoleSwingUp-v0"),
        step,
        terminal_reward=terminal,
        horizon=15,
        angles=[2],
        learner=LEARNER,
        planner=PLANNER,
        seed=seed,
    )
    return learner.run(args.episodes, out=args.out / f"seed_{seed}")


def main():
    args = seed_args(__doc__, "out/python_cartpole", 3, 15)
    rows, late, late_held, plan, held_by = [], [], [], [], []
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for seed in seeds:
        records = run_seed(seed, args)
        for r in records:
            steps = len(r["actions"])
            rows.append(
                {
                    "seed": seed,
                    "episode": r["episode"],
                    "cost": -dict(r["outcome"])["env_return"],
                    "held": int(held(r)),
                    "random": int(r["random"]),
                    "plan_ms_per_step": 1e3 * r["timings"]["plan"] / steps,
                }
            )
            if not r["random"]:
                plan.append(r["timings"]["plan"] / steps)
        tail = rows[-LATE:]
        late.append(np.mean([t["cost"] for t in tail]))
        late_held.append(np.mean([t["held"] for t in tail]))
        held_by.append(any(t["held"] for t in rows[-args.episodes :]))
        print(f"seed {seed}: late cost {late[-1]:.2f}, held {late_held[-1]:.2f}", file=sys.stderr, flush=True)
    write_csv(args.out / "episodes.csv", rows)
    summary = {
        "env": "nnddp/CartPoleSwingUp-v0",
        "seeds": args.seeds,
        "episodes": args.episodes,
        "late_episodes": [args.episodes - LATE, args.episodes - 1],
        "late_cost_mean": float(np.mean(late)),
        "late_cost_per_seed": [round(float(c), 2) for c in late],
        "late_held_share": float(np.mean(late_held)),
        "seeds_held_by_last_episode": int(sum(held_by)),
        "plan_ms_per_step_median": 1e3 * float(np.median(plan)),
    }
    plt = pyplot()
    if plt is not None:
        costs = np.array([[r["cost"] for r in rows if r["seed"] == s] for s in seeds])
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(costs.T, color="0.8", lw=0.8)
        ax.plot(costs.mean(axis=0), color="C0", lw=2, label="networks, mean over seeds")
        ax.set(xlabel="episode", ylabel="cost", title="cart-pole swing-up from Python")
        ax.legend()
        fig.savefig(args.out / "cost.png", dpi=120, bbox_inches="tight")
    finish(args.out, summary)


if __name__ == "__main__":
    main()
