"""MiniGrid **copy and combine** (paper §4.2, Fig. "Multitask training", bottom middle; appendix C).

Two primitives are trained on task A (Pickup); the model is extended with a copy of itself (``combine(model, model)``:
four primitives, the same behaviour and value at the moment of copying) and the four-primitive model is trained on task
B (Unlock). It is compared with four fresh primitives trained on B from scratch for the same number of frames (the
paper's other baselines, MLSH and option-critic, are not part of this package). Printed: success on A, the copy's
equivalence check, the learning curves on B and the share of steps each of the four primitives acts on B.

Evaluation samples actions (``deterministic=False``): a deterministic MiniGrid policy easily loops forever.

    python examples/minigrid_copy_combine.py
    python examples/minigrid_copy_combine.py --timesteps 2000000 --seeds 0 1 2 --eval-episodes 500   # paper scale
"""

import torch as th
from _common import (
    Timer,
    a2c,
    evaluate,
    fmt,
    fmt_curve,
    make_env,
    mean_std,
    minigrid_policy_kwargs,
    parse,
    parser,
    train_and_track,
    write_json,
)
from stable_baselines3.common.utils import obs_as_tensor

from sb3_primitives.tools.transfer import combine, transfer_to_env

TASK_A, TASK_B = "Primitives-Pickup-v0", "Primitives-Unlock-v0"


def copy_gap(model, model4, env) -> tuple[float, float]:
    """Max |difference| of the action log-probs and of V between the 2-primitive model and its 4-primitive copy."""
    obs = obs_as_tensor(env.reset(), model.device)
    with th.no_grad():
        d2, d4 = model.policy.get_distribution(obs), model4.policy.get_distribution(obs)
        actions = th.arange(int(env.action_space.n)).repeat(env.num_envs, 1)
        gap = max(float((d2.log_prob(a) - d4.log_prob(a)).abs().max()) for a in actions.T)
        value_gap = float((model.policy.predict_values(obs) - model4.policy.predict_values(obs)).abs().max())
    return gap, value_gap


def main() -> None:
    p = parser(__doc__, timesteps=10_000, eval_episodes=10)
    p.add_argument("--n-points", type=int, default=2, help="evaluations along the training on B")
    args = parse(p)
    n_points = 1 if args.smoke else args.n_points
    print(f"MiniGrid copy and combine: 2 primitives on {TASK_A} (A) -> copied to 4 -> {TASK_B} (B), {args.timesteps} frames")
    report: dict = {"timesteps": args.timesteps, "runs": []}
    final = {"copy+combine": [], "scratch-4": []}
    for seed in args.seeds:
        with Timer() as timer:
            model = a2c(make_env(TASK_A, args.n_envs, seed), seed, minigrid_policy_kwargs(2, args.smoke), True, args.verbose)
            model.learn(args.timesteps)
            on_a = evaluate(model, TASK_A, args.eval_episodes, seed, deterministic=False)
            env_b = make_env(TASK_B, args.n_envs, seed + 1)
            model4 = transfer_to_env(combine(model, model), env_b)  # K: 2 -> 4, then the new task
            gap, value_gap = copy_gap(model, model4, env_b)
            curve = train_and_track(model4, TASK_B, args.timesteps, n_points, args.eval_episodes, seed, deterministic=False)
        print(f"[seed {seed}] A (2 primitives): {fmt(on_a)}")
        print(f"[seed {seed}] copy check on B observations: max |dlog pi| {gap:.2e}, max |dV| {value_gap:.2e}")
        print(f"[seed {seed}] copy+combine B curve: {fmt_curve(curve)}  [{timer.seconds:.0f}s]")
        print(f"[seed {seed}] copy+combine B final: {fmt(curve[-1][1])}")
        with Timer() as timer:
            scratch = a2c(
                make_env(TASK_B, args.n_envs, seed + 1), seed, minigrid_policy_kwargs(4, args.smoke), True, args.verbose
            )
            scratch_curve = train_and_track(scratch, TASK_B, args.timesteps, n_points, args.eval_episodes, seed, False)
        print(f"[seed {seed}] scratch-4    B curve: {fmt_curve(scratch_curve)}  [{timer.seconds:.0f}s]")
        print(f"[seed {seed}] scratch-4    B final: {fmt(scratch_curve[-1][1])}")
        final["copy+combine"].append(curve[-1][1].success_rate)
        final["scratch-4"].append(scratch_curve[-1][1].success_rate)
        report["runs"].append(
            dict(
                seed=seed,
                on_a=on_a,
                copy_gap=dict(log_prob=gap, value=value_gap),
                curve_b=[dict(frames=f, result=r) for f, r in curve],
                scratch_curve_b=[dict(frames=f, result=r) for f, r in scratch_curve],
            )
        )
    print(f"success on B after {args.timesteps} frames on B:")
    for method, values in final.items():
        print(f"  {method:13s} {mean_std(values)}")
    write_json(args.json, report)


if __name__ == "__main__":
    main()
