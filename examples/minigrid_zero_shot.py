"""MiniGrid **zero-shot generalisation** (paper §4.2, Fig. "Multitask training", bottom right; appendix C).

A set of primitives is trained on task C (UnlockPickup: unlock a door, then pick up an object) and evaluated, with no
further training, on task A (Pickup) and task B (Unlock). The three tasks share one observation layout and one mission
vocabulary, so the same model runs on all three. Printed: the success rate on C, A and B and the share of steps each
primitive acts on each task (the paper's observation: the primitives specialise so that they are active in both A and
B). A flat A2C policy trained on C is evaluated the same way for comparison.

Evaluation samples actions (``deterministic=False``): a deterministic MiniGrid policy easily loops forever.

    python examples/minigrid_zero_shot.py
    python examples/minigrid_zero_shot.py --timesteps 5000000 --seeds 0 1 2 --eval-episodes 500   # paper scale
"""

from _common import Timer, a2c, evaluate, fmt, make_env, mean_std, minigrid_policy_kwargs, parse, parser, write_json

TASK_A, TASK_B, TASK_C = "Primitives-Pickup-v0", "Primitives-Unlock-v0", "Primitives-UnlockPickup-v0"


def main() -> None:
    p = parser(__doc__, timesteps=20_000, eval_episodes=10)
    p.add_argument("--n-primitives", type=int, default=4, help="primitives trained on C (default %(default)s)")
    args = parse(p)
    print(f"MiniGrid zero-shot: train on {TASK_C} (C) for {args.timesteps} frames, evaluate on C, A, B")
    report: dict = {"timesteps": args.timesteps, "runs": []}
    summary: dict[str, dict[str, list[float]]] = {}
    for seed in args.seeds:
        for method, n_primitives in (("primitives", args.n_primitives), ("flat", None)):
            with Timer() as timer:
                model = a2c(
                    make_env(TASK_C, args.n_envs, seed),
                    seed,
                    minigrid_policy_kwargs(n_primitives, args.smoke),
                    n_primitives is not None,
                    args.verbose,
                )
                model.learn(args.timesteps)
                results = {
                    name: evaluate(model, task, args.eval_episodes, seed, deterministic=False)
                    for name, task in (("C", TASK_C), ("A", TASK_A), ("B", TASK_B))
                }
            for name, result in results.items():
                print(f"[seed {seed}] {method:10s} on {name} (zero-shot: {name != 'C'}): {fmt(result)}")
                summary.setdefault(method, {}).setdefault(name, []).append(result.success_rate)
            print(f"[seed {seed}] {method:10s} [{timer.seconds:.0f}s]")
            report["runs"].append(dict(seed=seed, method=method, results=results))
    print("success rates:")
    for method, per_task in summary.items():
        print(f"  {method:10s} " + "  ".join(f"{name}: {mean_std(values)}" for name, values in per_task.items()))
    write_json(args.json, report)


if __name__ == "__main__":
    main()
