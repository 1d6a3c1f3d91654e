"""MiniGrid **retrain** (paper §4.2, Fig. "Multitask training", bottom left; appendix C).

Two primitives are trained on task A (Pickup) and transferred to task B (Unlock), where they keep training. The
baseline ("transfer A2C") is a flat A2C policy trained on A the same way and fine-tuned on B. Both use the paper's A2C
hyperparameters (appendix C) and the same CNN + mission-GRU extractor. The script prints the success rate on A after
phase 1 and the learning curve on B (success rate after each chunk of fine-tuning); the paper's claim is that the
primitives reach a high success rate on B with fewer frames.

Evaluation samples actions (``deterministic=False``): a deterministic MiniGrid policy easily loops forever.

    python examples/minigrid_retrain.py                      # small default budget (minutes on 2 cores)
    python examples/minigrid_retrain.py --timesteps 2000000 --seeds 0 1 2 --eval-episodes 500   # paper scale
"""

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

from sb3_primitives.tools.transfer import transfer_to_env

TASK_A, TASK_B = "Primitives-Pickup-v0", "Primitives-Unlock-v0"


def main() -> None:
    p = parser(__doc__, timesteps=10_000, eval_episodes=10)
    p.add_argument("--n-points", type=int, default=2, help="evaluations along the fine-tuning on B")
    args = parse(p)
    n_points = 1 if args.smoke else args.n_points
    print(f"MiniGrid retrain: {TASK_A} (A) -> {TASK_B} (B), {args.timesteps} frames per phase, seeds {args.seeds}")
    report: dict = {"timesteps": args.timesteps, "runs": []}
    final = {"primitives": [], "flat": []}
    for seed in args.seeds:
        for method, n_primitives in (("primitives", 2), ("flat", None)):
            with Timer() as timer:
                model = a2c(
                    make_env(TASK_A, args.n_envs, seed),
                    seed,
                    minigrid_policy_kwargs(n_primitives, args.smoke),
                    primitives=n_primitives is not None,
                    verbose=args.verbose,
                )
                model.learn(args.timesteps)
                on_a = evaluate(model, TASK_A, args.eval_episodes, seed, deterministic=False)
                # phase 2: the same primitives (or the same flat policy) in a new model for B
                model_b = transfer_to_env(model, make_env(TASK_B, args.n_envs, seed + 1))
                curve = train_and_track(
                    model_b, TASK_B, args.timesteps, n_points, args.eval_episodes, seed, deterministic=False
                )
            print(f"[seed {seed}] {method:10s} A after {args.timesteps} frames: {fmt(on_a)}")
            print(f"[seed {seed}] {method:10s} B curve (frames: success): {fmt_curve(curve)}  [{timer.seconds:.0f}s]")
            print(f"[seed {seed}] {method:10s} B final: {fmt(curve[-1][1])}")
            final[method].append(curve[-1][1].success_rate)
            report["runs"].append(
                dict(seed=seed, method=method, on_a=on_a, curve_b=[dict(frames=f, result=r) for f, r in curve])
            )
    print("success on B after fine-tuning:")
    for method, values in final.items():
        print(f"  {method:10s} {mean_std(values)}")
    write_json(args.json, report)


if __name__ == "__main__":
    main()
