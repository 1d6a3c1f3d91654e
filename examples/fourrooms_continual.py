"""Four-rooms **continual learning** 2 -> 4 -> 8 goals (paper §4.2, Fig. "Continual Learning Scenario"; appendix E).

One model is trained on Four-rooms with 2 hidden goals (``Primitives-FourRooms2Goals-v0``) until its evaluated
success rate reaches 100 %, then on 4 goals until 100 %, then on 8 goals until 60 % (the paper's thresholds), each
stage within a step budget. Success is measured with the policy acting as in training (stochastic). The
runner (``sb3_primitives.tools.continual.run_continual``) records the frames each stage took and the share of steps each
primitive acted. It runs two primitives (``sb3_primitives.A2C``) and the flat baseline (stock ``stable_baselines3.A2C``)
with the paper's A2C hyperparameters. The paper's claim: the primitives need fewer frames, and the gap grows with the
harder tasks. (The paper's encoder is a GRU over the one-hot position; here an MLP over the same one-hot.)

A stage that runs out of budget before its threshold is reported as "not reached" and counted with its whole budget.

    python examples/fourrooms_continual.py
    python examples/fourrooms_continual.py --timesteps 10000000 --seeds 0 1 2 --eval-episodes 500 --eval-freq 50000
"""

import re

import stable_baselines3 as sb3
from _common import A2C_PAPER, Timer, make_env, mean_std, parse, parser, write_json

import sb3_primitives
from sb3_primitives.tools.continual import Stage, four_rooms_stages, run_continual


def main() -> None:
    p = parser(__doc__, timesteps=20_000, eval_episodes=20)
    p.add_argument("--eval-freq", type=int, default=10_000, help="frames between evaluations (default %(default)s)")
    p.add_argument("--n-primitives", type=int, default=2, help="primitives (paper: 2)")
    args = parse(p)
    eval_freq = args.timesteps if args.smoke else args.eval_freq
    stages = four_rooms_stages(args.timesteps)
    if args.smoke:  # short episodes (``--smoke``): the stage ids stay the paper's
        from _common import env_kwargs

        stages = [Stage(s.env_id, s.threshold, s.max_timesteps, env_kwargs(s.env_id)) for s in stages]
    print(
        "Four-rooms continual: "
        + " -> ".join(f"{s.env_id} (threshold {s.threshold:.0%})" for s in stages)
        + f", at most {args.timesteps} frames per stage"
    )
    report: dict = {"timesteps": args.timesteps, "runs": []}
    frames: dict[str, list[list[int]]] = {"primitives": [], "flat": []}
    for seed in args.seeds:
        for method in ("primitives", "flat"):
            env = make_env(stages[0].env_id, args.n_envs, seed)
            if method == "primitives":
                policy_kwargs = dict(n_primitives=args.n_primitives, net_arch=[64], latent_dim=16)
                model = sb3_primitives.A2C("MlpPolicy", env, seed=seed, policy_kwargs=policy_kwargs, **A2C_PAPER)
            else:
                model = sb3.A2C("MlpPolicy", env, seed=seed, policy_kwargs=dict(net_arch=[64]), **A2C_PAPER)
            with Timer() as timer:
                result = run_continual(model, stages, eval_freq=eval_freq, n_eval_episodes=args.eval_episodes, seed=seed)
            for stage in result.stages:
                usage = "" if stage.usage is None else ", usage " + "/".join(f"{u:.2f}" for u in stage.usage)
                status = "reached" if stage.reached else "NOT reached"
                print(
                    f"[seed {seed}] {method:10s} {stage.env_id}: {stage.frames} frames, success {stage.success_rate:.2f} "
                    f"({status}){usage}"
                )
            print(f"[seed {seed}] {method:10s} total {result.total_frames} frames [{timer.seconds:.0f}s]")
            frames[method].append(result.frames_per_stage)
            report["runs"].append(dict(seed=seed, method=method, result=result.to_dict()))
    print("frames per stage (mean ± std over seeds):")
    for method, per_seed in frames.items():
        columns = list(zip(*per_seed, strict=True))
        print(
            f"  {method:10s} "
            + "  ".join(f"{label(s.name)}: {mean_std(c, digits=0)}" for s, c in zip(stages, columns, strict=True))
        )
    write_json(args.json, report)


def label(env_id: str) -> str:
    """:return: a stage's short name: ``Primitives-FourRooms4Goals-v0`` -> ``FourRooms4Goals``."""
    return re.sub(r"^Primitives-|-v\d+$", "", env_id)


if __name__ == "__main__":
    main()
