"""Training throughput: stock SB3 / sb3-contrib against the primitives, every row measured in the same run.

Frames per second of ``learn`` (rollouts and updates), one thread, the measurements interleaved (``--repeats`` rounds,
each variant once per round in turn, the best round kept: robust to bursts of load on a shared machine). Each
primitive has the network of the stock policy it sits beside, so K primitives do K times its work; the question is
what the ensemble adds beyond that. One command prints every table:

- ``CartPole-v1`` (``MlpPolicy``, 64-64): SB3 PPO, PrimitivesPPO K = 1, 4, 16, and K=4 with torch's fused Adam
  (``optimizer_kwargs={"fused": True}``, opt-in). Targets: K=4 >= 0.8x stock, K=16 >= 0.5x K=1.
- ``Primitives-Pickup-v0`` (the paper's MiniGrid task; 8 envs, n_steps 128, batch 256, 4 epochs): SB3 PPO with its
  default ``MultiInputPolicy``, SB3 PPO and PrimitivesPPO K=4 with the paper's extractor
  (``MiniGridFeaturesExtractor``, CNN + mission GRU), the last also with fused Adam. Targets: K=4 >= 0.6x stock with
  the same extractor and >= 0.4x stock's default policy.
- ``Primitives-Pickup-v0`` recurrent (the paper's MiniGrid architecture with a GRU per primitive after the extractor,
  appendix C): sb3-contrib's RecurrentPPO with the same extractor (its LSTM), RecurrentPrimitivesPPO K=4.

Each row also splits its time per frame into the rollout (``collect_rollouts``: env steps and the policy's act) and
the update (``train``). Each table ends with what 10M frames (the paper's MiniGrid budget) cost at the measured rate
and, where it has rows of several K, the **marginal cost of one primitive** (us per frame, from the two largest K) and
the largest marginal cost at which each target can be met: a row of K primitives costs at least its reference's time
plus ``K - K_ref`` marginal costs (``K_ref = 1`` against stock SB3: K=1 no dearer than stock). A target whose
allowance is below the measured cost needs less work per primitive; less overhead alone cannot meet it. The
columns ``MFLOP/f`` (torch's ``FlopCounterMode`` over one more, untimed, iteration: the matmuls and convolutions of
the rollout and the update) and ``update GFLOP/s`` (the update's FLOPs over its time) say how much of a row's time is
arithmetic; the line "matmul arithmetic of one primitive" times the FLOPs one primitive adds at the machine's
batched-matmul rate (``torch.bmm`` on the stacked trunks' layer shape, measured in the same run): the part of the
marginal cost that no reduction of overhead removes.

    python benchmarks/throughput.py                       # every table (about 10 minutes)
    python benchmarks/throughput.py --cases cartpole --repeats 2
    python benchmarks/throughput.py --cartpole-recurrent  # RecurrentPPO vs RecurrentPrimitivesPPO on CartPole
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from torch.utils.flop_counter import FlopCounterMode

import sb3_primitives
from sb3_primitives import PPO
from sb3_primitives.envs import MiniGridFeaturesExtractor
from sb3_primitives.recurrent import RecurrentPrimitivesPPO

PAPER_FRAMES = 10_000_000
PAPER_EXTRACTOR = {"features_extractor_class": MiniGridFeaturesExtractor}
# torch's one-kernel Adam: not the default (its rounding differs from the for-loop Adam's, so what is learnt changes)
FUSED_ADAM = {"optimizer_kwargs": {"fused": True}}


@dataclass
class Variant:
    """One row: an algorithm, its policy and keyword arguments."""

    name: str
    algo: Callable[..., Any]
    policy: str
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    kwargs: dict[str, Any] = field(default_factory=dict)  # the algorithm's other keywords


@dataclass
class Case:
    """One table: an env, its hyperparameters, its rows and the ratios its targets name."""

    title: str
    env_id: str
    n_steps: int
    batch_size: int
    timesteps: int
    variants: list[Variant]
    targets: list[tuple[str, str, float]]  # (row, reference row, least ratio)
    n_primitives: dict[str, int] = field(default_factory=dict)  # row -> K (stock rows: absent)


def _recurrent_ppo() -> Callable[..., Any]:
    from sb3_contrib import RecurrentPPO

    return RecurrentPPO


def _preset(name: str, n_primitives: int, **overrides: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """:return: a preset's policy keywords (with ``n_primitives``) and its other keywords (``overrides`` over them)"""
    kwargs = {**sb3_primitives.preset(name, policy_kwargs={"n_primitives": n_primitives}), **overrides}
    return kwargs.pop("policy_kwargs"), kwargs


CASES: dict[str, Callable[[], Case]] = {
    "cartpole": lambda: Case(
        "CartPole-v1 (MlpPolicy, 64-64; n_steps 256, batch 256)",
        "CartPole-v1",
        256,
        256,
        16_384,
        [
            Variant("SB3 PPO", sb3.PPO, "MlpPolicy"),
            *(Variant(f"PrimitivesPPO K={k}", PPO, "MlpPolicy", {"n_primitives": k}) for k in (1, 4, 16)),
            Variant("K=4, fused Adam (opt-in)", PPO, "MlpPolicy", {"n_primitives": 4, **FUSED_ADAM}),
            Variant("K=4, competition preset", PPO, "MlpPolicy", *_preset("competition", n_primitives=4)),
            Variant(
                "K=4, competition preset without its cap",
                PPO,
                "MlpPolicy",
                *_preset("competition", n_primitives=4, selection_grad_ratio=None),
            ),
        ],
        [("PrimitivesPPO K=4", "SB3 PPO", 0.8), ("PrimitivesPPO K=16", "PrimitivesPPO K=1", 0.5)],
        {f"PrimitivesPPO K={k}": k for k in (1, 4, 16)},
    ),
    "minigrid": lambda: Case(
        "Primitives-Pickup-v0 (n_steps 128, batch 256)",
        "Primitives-Pickup-v0",
        128,
        256,
        8_192,
        [
            Variant("SB3 PPO, default MultiInputPolicy", sb3.PPO, "MultiInputPolicy"),
            Variant("SB3 PPO, paper extractor", sb3.PPO, "MultiInputPolicy", PAPER_EXTRACTOR),
            Variant("PrimitivesPPO K=4, paper extractor", PPO, "MultiInputPolicy", {**PAPER_EXTRACTOR, "n_primitives": 4}),
            Variant(
                "K=4, paper extractor, fused Adam (opt-in)",
                PPO,
                "MultiInputPolicy",
                {**PAPER_EXTRACTOR, "n_primitives": 4, **FUSED_ADAM},
            ),
        ],
        [
            ("PrimitivesPPO K=4, paper extractor", "SB3 PPO, paper extractor", 0.6),
            ("PrimitivesPPO K=4, paper extractor", "SB3 PPO, default MultiInputPolicy", 0.4),
        ],
    ),
    "minigrid-recurrent": lambda: Case(
        "Primitives-Pickup-v0, recurrent (n_steps 128, batch 256; cells of 128 after the paper extractor)",
        "Primitives-Pickup-v0",
        128,
        256,
        8_192,
        [
            Variant("RecurrentPPO (LSTM), paper extractor", _recurrent_ppo(), "MultiInputLstmPolicy", PAPER_EXTRACTOR),
            Variant(
                "RecurrentPrimitivesPPO K=4 (GRU)",
                RecurrentPrimitivesPPO,
                "MultiInputPolicy",
                {**PAPER_EXTRACTOR, "n_primitives": 4},
            ),
        ],
        [],
    ),
    "cartpole-recurrent": lambda: Case(
        "CartPole-v1, recurrent (cells of 128; n_steps 128, batch 128)",
        "CartPole-v1",
        128,
        128,
        16_384,
        [
            Variant("RecurrentPPO (LSTM)", _recurrent_ppo(), "MlpLstmPolicy"),
            Variant(
                "K=1 LSTM, pi/vf cells",
                RecurrentPrimitivesPPO,
                "MlpPolicy",
                dict(n_primitives=1, rnn_type="lstm", share_features_extractor=False),
            ),
            Variant(
                "K=4 LSTM, pi/vf cells",
                RecurrentPrimitivesPPO,
                "MlpPolicy",
                dict(n_primitives=4, rnn_type="lstm", share_features_extractor=False),
            ),
            Variant("K=4 GRU (default)", RecurrentPrimitivesPPO, "MlpPolicy", dict(n_primitives=4)),
        ],
        [("K=4 LSTM, pi/vf cells", "RecurrentPPO (LSTM)", 0.6)],
    ),
}
DEFAULT_CASES = ("cartpole", "minigrid", "minigrid-recurrent")


@dataclass
class Measurement:
    """One row's rate and where its time goes (microseconds per frame)."""

    fps: float
    rollout_us: float
    update_us: float
    rollout_flops: float = 0.0  # per frame (torch's FlopCounterMode: matmuls and convolutions, forward and backward)
    update_flops: float = 0.0

    @property
    def update_gflops(self) -> float:
        """The update's arithmetic rate, GFLOP per second of update time (0 when not counted)."""
        return self.update_flops / self.update_us / 1e3 if self.update_us > 0 else 0.0


def _timed(method: Callable[..., Any], total: list[float]) -> Callable[..., Any]:
    """:return: ``method`` adding its wall time to ``total[0]``"""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return method(*args, **kwargs)
        finally:
            total[0] += time.perf_counter() - start

    return wrapper


def _counted(method: Callable[..., Any], total: list[float]) -> Callable[..., Any]:
    """:return: ``method`` adding the FLOPs it runs (torch's ``FlopCounterMode``) to ``total[0]``"""

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with FlopCounterMode(display=False) as counter:
            out = method(*args, **kwargs)
        total[0] += counter.get_total_flops()
        return out

    return wrapper


def frames_per_second(case: Case, variant: Variant, timesteps: int, n_envs: int, seed: int) -> Measurement:
    """
    :return: frames per second of ``learn(timesteps)`` after one warm-up rollout and update, the time per frame of
        its rollouts and of its updates, and the FLOPs per frame of each (counted over one more, untimed, iteration)
    """
    env = make_vec_env(case.env_id, n_envs=n_envs, seed=seed)
    model = variant.algo(
        variant.policy,
        env,
        n_steps=case.n_steps,
        batch_size=case.batch_size,
        n_epochs=4,
        seed=seed,
        policy_kwargs=dict(variant.policy_kwargs),
        **variant.kwargs,
    )
    model.learn(n_envs * case.n_steps)  # warm-up iteration (allocations, first dispatches)
    collect, train = model.collect_rollouts, model.train
    rollout_flops, update_flops = [0.0], [0.0]
    model.collect_rollouts, model.train = _counted(collect, rollout_flops), _counted(train, update_flops)
    model.learn(n_envs * case.n_steps, reset_num_timesteps=False)  # one iteration counted, not timed
    model.collect_rollouts, model.train = collect, train
    counted = n_envs * case.n_steps
    rollout, update = [0.0], [0.0]
    model.collect_rollouts = _timed(model.collect_rollouts, rollout)
    model.train = _timed(model.train, update)
    start = time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    rate = timesteps / (time.perf_counter() - start)
    env.close()
    return Measurement(
        rate, rollout[0] / timesteps * 1e6, update[0] / timesteps * 1e6, rollout_flops[0] / counted, update_flops[0] / counted
    )


def matmul_rate(batch: int, width: int, n: int, seconds: float = 0.3) -> float:
    """:return: GFLOP/s of ``torch.bmm`` on ``(n, batch, width) @ (n, width, width)`` (a stacked trunk's layer)"""
    x, w = th.randn(n, batch, width), th.randn(n, width, width)
    for _ in range(10):
        th.bmm(x, w)
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        th.bmm(x, w)
        calls += 1
    return 2 * n * batch * width * width * calls / (time.perf_counter() - start) / 1e9


def marginal_bounds(case: Case, best: dict[str, Measurement], matmul_gflops: float | None = None) -> list[str]:
    """
    :param matmul_gflops: The machine's batched-matmul rate (:func:`matmul_rate`); None: no arithmetic line
    :return: lines: the marginal cost of one primitive (us per frame, from the two largest K of the case), the time
        of the matmul FLOPs it adds at ``matmul_gflops``, and, per target whose row has a K, the largest marginal cost
        at which it can be met (module docstring)
    """
    rows = sorted((k, name) for name, k in case.n_primitives.items() if name in best)
    if len(rows) < 2:
        return []
    (k_a, row_a), (k_b, row_b) = rows[-2], rows[-1]
    us = {name: 1e6 / m.fps for name, m in best.items()}
    marginal = (us[row_b] - us[row_a]) / (k_b - k_a)
    lines = [f"marginal cost of one primitive ({row_a} -> {row_b}): {marginal:.1f} us/frame"]
    a, b = best[row_a], best[row_b]
    if b.update_flops > a.update_flops > 0 and matmul_gflops:
        # the matmul FLOPs one primitive adds, timed at the machine's batched-matmul rate: what no overhead cut removes
        flops = (b.rollout_flops + b.update_flops - a.rollout_flops - a.update_flops) / (k_b - k_a)
        floor = flops / matmul_gflops / 1e3
        lines.append(
            f"matmul arithmetic of one primitive: {flops / 1e6:.2f} MFLOP/frame = {floor:.1f} us/frame at "
            f"{matmul_gflops:.0f} GFLOP/s ({floor / marginal:.0%} of its marginal cost; the rest is elementwise work "
            "and overhead)"
        )
    for row, ref, least in case.targets:
        k = case.n_primitives.get(row)
        if k is None:
            continue
        # row's time >= ref's + (k - k_ref) x marginal, k_ref = 1 against stock (K=1 no dearer than stock)
        extra = k - case.n_primitives.get(ref, 1)
        if extra <= 0:
            continue
        allowed = us[ref] * (1.0 / least - 1.0) / extra
        verdict = "within" if marginal <= allowed else "ABOVE: less overhead alone cannot meet it"
        lines.append(f"{row} >= {least}x {ref} needs a marginal cost <= {allowed:.1f} us/frame ({verdict})")
    return lines


def run_case(case: Case, args: argparse.Namespace) -> dict[str, Measurement]:
    """:return: the best round of every row over the interleaved rounds, printed as a table."""
    timesteps = args.timesteps or case.timesteps
    best: dict[str, Measurement] = {}
    for _ in range(args.repeats):
        for variant in case.variants:
            measured = frames_per_second(case, variant, timesteps, args.n_envs, args.seed)
            if variant.name not in best or measured.fps > best[variant.name].fps:
                best[variant.name] = measured
    reference = case.variants[0].name
    width = max(len(v.name) for v in case.variants) + 2
    print(f"\n{case.title}, best of {args.repeats}, {timesteps} frames per measurement")
    print(
        f"{'policy':<{width}}{'fps':>8}{'vs ' + reference[:18]:>22}{'10M frames':>12}{'rollout us/f':>14}{'update us/f':>13}"
        f"{'MFLOP/f':>9}{'update GFLOP/s':>16}"
    )
    for name, m in best.items():
        print(
            f"{name:<{width}}{m.fps:>8.0f}{m.fps / best[reference].fps:>22.2f}{PAPER_FRAMES / m.fps / 3600:>11.1f}h"
            f"{m.rollout_us:>14.1f}{m.update_us:>13.1f}"
            f"{(m.rollout_flops + m.update_flops) / 1e6:>9.2f}{m.update_gflops:>16.1f}"
        )
    for row, ref, least in case.targets:
        ratio = best[row].fps / best[ref].fps
        print(f"target {row} >= {least}x {ref}: {'met' if ratio >= least else 'NOT met'} ({ratio:.2f})")
    matmul_gflops = None
    if len(case.n_primitives) > 1:  # the stacked trunks' layer of the largest K: 2K rows of (batch, 64) @ (64, 64)
        matmul_gflops = matmul_rate(case.batch_size, 64, 2 * max(case.n_primitives.values()))
    for line in marginal_bounds(case, best, matmul_gflops):
        print(line)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=list(DEFAULT_CASES), choices=list(CASES), metavar="CASE")
    parser.add_argument("--cartpole-recurrent", action="store_true", help="only the CartPole recurrent table")
    parser.add_argument("--timesteps", type=int, default=0, help="frames per measurement (0: the case's own)")
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds, best kept")
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    print(
        f"sb3-primitives {sb3_primitives.__version__}, stable-baselines3 {sb3.__version__}, torch {th.__version__}, "
        f"{args.threads} thread(s), {args.n_envs} envs"
    )
    for name in ["cartpole-recurrent"] if args.cartpole_recurrent else args.cases:
        run_case(CASES[name](), args)


if __name__ == "__main__":
    main()
