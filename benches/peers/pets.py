"""nnddp against a real peer on the same task: mbrl-lib's PETS (Chua et al. 2018; its own
probabilistic ensemble, trainer and CEM agent, the settings of its `pets_cartpole`
example) and nnddp from Python, on Gymnasium's Pendulum-v1 or the cart-pole swing-up
(`nnddp/CartPoleSwingUp-v0`) with the same start states.

    python benches/peers/pets.py --seeds 3 --out out/peers/pets
    python benches/peers/pets.py --env cartpole --seeds 3 --out out/peers/pets_cartpole

(in a virtual environment with `mbrl`, `torch` and the package of `python/`;
`benches/peers/pets.sh` makes one). On the pendulum both run 10 episodes per seed, the
first with random actions; on the cart-pole 15, the first three random, nnddp with the
settings of `python/examples/cartpole.py` and PETS planning on the same reward nnddp's
planner gets (`Reward.cartpole_swingup()`: PILCO's cost with the track's end, on the state
a step reaches, PETS's convention). nnddp runs first and PETS resets the environment with the seed of each of
nnddp's episodes, so that episode k of both starts in the same state. Reported per arm:
cost per episode (Gymnasium's), planning time per control step, training time per
episode. PETS's reduction to fit a 2-core machine is a flag (`--particles`, default 5
instead of mbrl-lib's 20), stated in the output. Writes `episodes.csv`,
`summary.json` and `pets.png`; prints the summary as its last line.
"""

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import omegaconf
import torch

import mbrl.env.termination_fns as termination_fns
import mbrl.models
import mbrl.planning
import mbrl.util.common
import nnddp

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "python" / "examples"))
import cartpole as cartpole_example  # noqa: E402 (the example's settings, not a copy)

CONF = Path(mbrl.__file__).parent / "examples" / "conf"


def pendulum_reward(act: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """Gymnasium's pendulum cost on the state a step reaches (PETS's reward convention)."""
    theta = torch.atan2(next_obs[:, 1], next_obs[:, 0])
    cost = theta**2 + 0.1 * next_obs[:, 2] ** 2 + 0.001 * act[:, 0] ** 2
    return -cost.view(-1, 1)


def cartpole_reward(act: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """The planner's cart-pole reward (`CartPoleReward` with the track's end and its
    penalty, the defaults): `e g + p (g − 1) − 1`, `e = exp(−d² / (2 · 0.25²))`,
    `g = 1 − sigmoid((|x| − 2.4) / 0.05)`, `p = 1`, on `[x, ẋ, cos θ, sin θ, θ̇]`."""
    x, c, s = next_obs[:, 0], next_obs[:, 2], next_obs[:, 3]
    e = torch.exp(-((x + s) ** 2 + (c - 1.0) ** 2) / (2 * 0.25**2))
    g = 1.0 - torch.sigmoid((x.abs() - 2.4) / 0.05)
    return (e * g + (g - 1.0) - 1.0).view(-1, 1)


#: Per task: the Gymnasium id, PETS's reward, episodes, random episodes, and nnddp's run.
TASKS = {
    "pendulum": ("Pendulum-v1", pendulum_reward, 10, 1),
    "cartpole": ("nnddp/CartPoleSwingUp-v0", cartpole_reward, 15, 3),
}


def pets_config(args, env):
    """mbrl-lib's own PETS settings (its example configs), on the CPU."""
    load = lambda *p: omegaconf.OmegaConf.load(CONF.joinpath(*p))
    over = load("overrides", "pets_cartpole.yaml")
    over.trial_length = env.spec.max_episode_steps
    over.num_steps = args.episodes * over.trial_length
    algorithm = load("algorithm", "pets.yaml")
    algorithm.num_particles = args.particles
    algorithm.initial_exploration_steps = args.random_episodes * over.trial_length
    algorithm.freq_train_model = over.freq_train_model
    algorithm.learned_rewards = False
    model = load("dynamics_model", "gaussian_mlp_ensemble.yaml")
    model.device = "cpu"
    # mbrl 0.2.0's pins (hydra-core 1.0, omegaconf 2.0) do not import on Python 3.11;
    # under hydra-core 1.3 the model instantiates its own activation, as it did under 1.0.
    model["_recursive_"] = False
    optimizer = {
        "_target_": "mbrl.planning.CEMOptimizer",
        "num_iterations": over.cem_num_iters,
        "elite_ratio": over.cem_elite_ratio,
        "population_size": over.cem_population_size,
        "alpha": over.cem_alpha,
        "lower_bound": "???",
        "upper_bound": "???",
        "return_mean_elites": True,
        "device": "cpu",
        "clipped_normal": over.cem_clipped_normal,
    }
    agent = omegaconf.OmegaConf.to_container(algorithm.agent, resolve=False)
    agent.update(planning_horizon=over.planning_horizon, optimizer_cfg=optimizer, verbose=False)
    agent["_recursive_"] = False  # the agent builds its optimizer itself (as under hydra 1.0)
    algorithm.agent = agent
    return omegaconf.OmegaConf.create(
        {"algorithm": algorithm, "dynamics_model": model, "overrides": over, "device": "cpu", "seed": 0}
    )


def run_pets(args, seed, reset_seeds):
    env = gym.make(args.env_id)
    cfg = pets_config(args, env)
    cfg.seed = seed
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(seed)
    obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
    model = mbrl.util.common.create_one_dim_tr_model(cfg, obs_shape, act_shape)
    buffer = mbrl.util.common.create_replay_buffer(cfg, obs_shape, act_shape, rng=rng)
    # No termination in the model: leaving the track is charged by the reward, as for
    # nnddp's planner (a terminated rollout would stop paying the cost of the steps lost).
    model_env = mbrl.models.ModelEnv(env, model, termination_fns.no_termination, args.reward_fn, generator=generator)
    trainer = mbrl.models.ModelTrainer(model, optim_lr=cfg.overrides.model_lr, weight_decay=cfg.overrides.model_wd)
    agent = mbrl.planning.create_trajectory_optim_agent_for_model(
        model_env, cfg.algorithm.agent, num_particles=cfg.algorithm.num_particles
    )
    random_agent = mbrl.planning.RandomAgent(env)
    env.action_space.seed(seed)
    rows, steps = [], 0
    for episode, reset_seed in enumerate(reset_seeds):
        obs, _ = env.reset(seed=reset_seed)
        agent.reset()
        cost, plan_s, train_s, done = 0.0, [], 0.0, False
        while not done:
            if episode >= args.random_episodes and steps % cfg.algorithm.freq_train_model == 0:
                t = time.perf_counter()
                mbrl.util.common.train_model_and_save_model_and_data(model, trainer, cfg.overrides, buffer)
                train_s += time.perf_counter() - t
            t = time.perf_counter()
            action = (random_agent if episode < args.random_episodes else agent).act(obs)
            plan_s.append(time.perf_counter() - t)
            next_obs, reward, terminated, truncated, _ = env.step(action)
            buffer.add(obs, action, next_obs, reward, terminated, truncated)
            obs, cost, steps = next_obs, cost - reward, steps + 1
            done = terminated or truncated
        rows.append({"arm": "pets", "seed": seed, "episode": episode, "cost": cost,
                     "plan_ms_per_step": 1e3 * float(np.median(plan_s)), "train_s": train_s})
        print(f"pets seed {seed} episode {episode}: cost {cost:.1f}", file=sys.stderr, flush=True)
    return rows


def nnddp_learner(args, seed):
    env = gym.make(args.env_id)
    if args.env == "pendulum":
        return nnddp.Learner(env, nnddp.Reward.pendulum(), horizon=20, angles=[0], seed=seed)
    step, terminal = nnddp.Reward.cartpole_swingup()
    return nnddp.Learner(env, step, terminal_reward=terminal, horizon=15, angles=[2],
                         learner=cartpole_example.LEARNER, planner=cartpole_example.PLANNER, seed=seed)


def run_nnddp(args, seed):
    records = nnddp_learner(args, seed).run(args.episodes)
    rows = []
    for r in records:
        steps = len(r["actions"])
        rows.append({"arm": "nnddp", "seed": seed, "episode": r["episode"],
                     "cost": -dict(r["outcome"])["env_return"],
                     "plan_ms_per_step": 1e3 * r["timings"]["plan"] / steps,
                     "train_s": r["timings"]["train"]})
    late = np.mean([x["cost"] for x in rows[args.episodes - 5 :]])
    print(f"nnddp seed {seed}: late cost {late:.1f}", file=sys.stderr)
    return rows, [r["seed"] for r in records]


def summarise(rows, args):
    out = {"env": args.env_id + " (gymnasium " + gym.__version__ + ")", "episodes": args.episodes,
           "late_episodes": [args.episodes - 5, args.episodes - 1],
           "pets_settings": f"mbrl {mbrl.__version__}, pets_cartpole example settings, "
                            f"{args.particles} particles (mbrl-lib: 20), CPU, torch threads {torch.get_num_threads()}"}
    for arm in ("nnddp", "pets"):
        mine = [r for r in rows if r["arm"] == arm]
        seeds = sorted({r["seed"] for r in mine})
        late = [np.mean([r["cost"] for r in mine if r["seed"] == s and r["episode"] >= args.episodes - 5]) for s in seeds]
        planned = [r for r in mine if r["episode"] >= args.random_episodes]
        out[arm] = {"late_cost_mean": float(np.mean(late)), "late_cost_per_seed": [round(float(c), 1) for c in late],
                    "plan_ms_per_step_median": float(np.median([r["plan_ms_per_step"] for r in planned])),
                    "train_s_per_episode_median": float(np.median([r["train_s"] for r in planned]))}
    out["pets_over_nnddp_plan_time"] = out["pets"]["plan_ms_per_step_median"] / out["nnddp"]["plan_ms_per_step_median"]
    return out


def plot(rows, args):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no pets.png", file=sys.stderr)
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for arm, colour in (("nnddp", "C0"), ("pets", "C1")):
        costs = np.array([[r["cost"] for r in rows if r["arm"] == arm and r["seed"] == s]
                          for s in sorted({r["seed"] for r in rows if r["arm"] == arm})])
        m, sd = costs.mean(axis=0), costs.std(axis=0)
        ax.plot(m, color=colour, label=arm)
        ax.fill_between(range(len(m)), m - sd, m + sd, color=colour, alpha=0.2)
    ax.set(xlabel="episode", ylabel="cost (mean ± std over seeds)", yscale="log" if args.env == "pendulum" else "linear",
           title=f"{args.env_id}: nnddp and PETS")
    ax.legend()
    fig.savefig(args.out / "pets.png", dpi=120, bbox_inches="tight")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("out/peers/pets"))
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--env", choices=sorted(TASKS), default="pendulum")
    p.add_argument("--episodes", type=int, help="episodes per seed (default: 10 pendulum, 15 cart-pole)")
    p.add_argument("--particles", type=int, default=5)
    p.add_argument("--merge", type=Path, nargs="*", help="only summarise these runs' episodes.csv")
    args = p.parse_args()
    args.env_id, args.reward_fn, episodes, args.random_episodes = TASKS[args.env]
    args.episodes = args.episodes or episodes
    args.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    rows = []
    for path in args.merge or []:
        with open(path) as f:
            rows += [{k: (v if k == "arm" else float(v)) for k, v in r.items()} for r in csv.DictReader(f)]
    seeds = [] if args.merge else range(args.first_seed, args.first_seed + args.seeds)
    for seed in seeds:
        mine, reset_seeds = run_nnddp(args, seed)
        rows += mine + run_pets(args, seed, reset_seeds)
        with open(args.out / "episodes.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    summary = summarise(rows, args)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot(rows, args)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
