"""Gymnasium's own Pendulum-v1 learned on-line from Python: the library's networks and
receding-horizon DDP through ``nnddp.Learner``, over several seeds.

    python python/examples/pendulum.py --out out/python_pendulum

Writes ``episodes.csv`` (cost per episode and seed, time per control step), ``summary.json``
and, with matplotlib installed, ``cost.png``; prints the summary as its last line. Each
seed is a resumable trial folder: a killed run started again continues where it stopped.
"""

import sys
import time

import gymnasium as gym
import numpy as np

import nnddp
from _outputs import finish, pyplot, seed_args, write_csv


def run_seed(seed, args, out):
    env = gym.make("Pendulum-v1")
    learner = nnddp.Learner(
        env, nnddp.Reward.pendulum(), horizon=args.horizon, angles=[0], seed=seed
    )
    start = time.perf_counter()
    records = learner.run(args.episodes, out=out / f"seed_{seed}")
    return records, time.perf_counter() - start


def main():
    def flags(p):
        p.add_argument("--horizon", type=int, default=20)

    args = seed_args(__doc__, "out/python_pendulum", 10, 10, flags)
    rows, late, plan, task, wall = [], [], [], [], 0.0
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        records, seconds = run_seed(seed, args, args.out)
        wall += seconds
        for r in records:
            steps = len(r["actions"])
            t = r["timings"]
            rows.append(
                {
                    "seed": seed,
                    "episode": r["episode"],
                    "cost": -r["total_reward"],
                    "env_cost": -dict(r["outcome"])["env_return"],
                    "plan_ms_per_step": 1e3 * t["plan"] / steps,
                    "env_ms_per_step": 1e3 * t["task"] / steps,
                    "train_s": t["train"],
                }
            )
            if not r["random"]:
                plan.append(t["plan"] / steps)
                task.append(t["task"] / steps)
        late.append(np.mean([-r["total_reward"] for r in records[args.episodes // 2 :]]))
        print(f"seed {seed}: late cost {late[-1]:.1f}", file=sys.stderr, flush=True)
    write_csv(args.out / "episodes.csv", rows)
    summary = {
        "env": "Pendulum-v1 (gymnasium)",
        "seeds": args.seeds,
        "episodes": args.episodes,
        "late_episodes": [args.episodes // 2, args.episodes - 1],
        "late_cost_mean": float(np.mean(late)),
        "late_cost_per_seed": [round(float(c), 2) for c in late],
        "plan_ms_per_step_median": 1e3 * float(np.median(plan)),
        "env_ms_per_step_median": 1e3 * float(np.median(task)),
        "env_share_of_plan": float(np.median(task) / np.median(plan)),
        "wall_seconds": wall,
    }
    plt = pyplot()
    if plt is not None:
        seeds = sorted({r["seed"] for r in rows})
        costs = np.array([[r["cost"] for r in rows if r["seed"] == s] for s in seeds])
        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(costs.T, color="0.8", lw=0.8)
        ax.plot(costs.mean(axis=0), color="C0", lw=2, label="networks, mean over seeds")
        ax.set(xlabel="episode", ylabel="cost", yscale="log", title="Pendulum-v1 from Python")
        ax.legend()
        fig.savefig(args.out / "cost.png", dpi=120, bbox_inches="tight")
    finish(args.out, summary)


if __name__ == "__main__":
    main()
