"""What a sharp selection does on Pendulum, state by state (a diagnostic for docs/DESIGN.md §1, "What a sharp
partition costs Pendulum"): PPO K=4 on the learning benchmark's Pendulum case at 2x its budget, then 10 stochastic
episodes from fixed starts (seeds 1000-1009), recording per step the acting primitive, alpha and every decoder's mean
torque. Variants: ``default`` (the package's defaults), ``c025`` (``"competition"`` with ``selection_grad_ratio=0.25``),
``c025_tau1`` (the same terms at tau = 1), ``fixed`` (no selection learnt: alpha 0.98 on the primitive of the state's
region, sign of cos(theta) x sign of theta-dot, the defaults' terms otherwise). Summaries in pendulum_partition_v0_9.json:
"top" is |theta| < 0.5; "switch" the share of steps whose acting primitive is not the previous step's; "spread" the
mean over steps of max_k - min_k of the decoders' mean torques.

    python benchmarks/results/pendulum_partition_v0_9.py VARIANT SEED 200000
"""

import json
import sys

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives import PPO

th.set_num_threads(1)
name, seed, budget = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
COMP = dict(balance_coef=1.0, coherence_coef=0.3, balance_horizon=50, selection_grad_ratio=0.25)
variants = {
    "c025": dict(COMP, policy_kwargs=dict(temperature="auto", target_alpha_entropy=0.2)),
    "c025_tau1": dict(COMP),
    "default": {},
    "fixed": {},  # a hand-made sharp partition by region (cos theta sign x theta-dot sign), no selection learning
}
if name.startswith("fixed"):
    from sb3_primitives.common import ensemble as _ens

    _orig = _ens.PrimitiveEnsemble.forward
    SHARP = 5.0  # alpha = e^5 / (e^5 + 3) = 0.98

    def _forward(self, obs, *args, **kwargs):
        out = _orig(self, obs, *args, **kwargs)
        region = (obs[:, 0] > 0).long() * 2 + (obs[:, 2] > 0).long()  # (B,)
        logits = SHARP * th.nn.functional.one_hot(region, 4).float()
        return out._replace(gate_logits=logits, log_alpha=th.log_softmax(logits, -1))

    _ens.PrimitiveEnsemble.forward = _forward
kw = variants[name]
env = make_vec_env("Pendulum-v1", n_envs=4, seed=seed)
model = PPO(
    "MlpPolicy",
    env,
    n_steps=1024,
    gae_lambda=0.95,
    gamma=0.9,
    n_epochs=10,
    ent_coef=0.0,
    learning_rate=1e-3,
    clip_range=0.2,
    seed=seed,
    **kw,
)
model.learn(budget)
pol = model.policy
ev = gym.make("Pendulum-v1")
rets, rows = [], []
for ep in range(10):
    obs, _ = ev.reset(seed=1000 + ep)
    ret, prev = 0.0, None
    for _t in range(200):
        with th.no_grad():
            step = pol.act(pol.obs_to_tensor(obs)[0], deterministic=False)
        a = step.actions.cpu().numpy()[0]
        k = int(step.chosen[0])
        theta = float(np.arctan2(obs[1], obs[0]))
        rows.append(
            dict(
                theta=theta,
                thdot=float(obs[2]),
                k=k,
                alpha=step.alpha[0].tolist(),
                means=step.action_params[0, :, 0].tolist(),
                a=float(a[0]),
                switch=prev is not None and prev != k,
            )
        )
        prev = k
        obs, r, term, trunc, _ = ev.step(np.clip(a, -2, 2))
        ret += r
    rets.append(ret)
std = th.exp(pol.log_std).detach().numpy().ravel().tolist() if hasattr(pol, "log_std") else None
top = [r for r in rows if abs(r["theta"]) < 0.5]
rest = [r for r in rows if abs(r["theta"]) >= 0.5]


def usage(rs):
    c = np.bincount([r["k"] for r in rs], minlength=pol.n_primitives)
    return (c / max(1, c.sum())).round(2).tolist()


def spread(rs):  # spread of the decoders' means among the primitives at those states
    return float(np.mean([np.ptp(r["means"]) for r in rs])) if rs else float("nan")


out = dict(
    name=name,
    seed=seed,
    budget=budget,
    ret_mean=float(np.mean(rets)),
    rets=[round(x) for x in rets],
    std=std,
    usage_top=usage(top),
    usage_rest=usage(rest),
    switch_top=float(np.mean([r["switch"] for r in top])) if top else None,
    switch_rest=float(np.mean([r["switch"] for r in rest])),
    n_top=len(top),
    maxalpha_top=float(np.mean([max(r["alpha"]) for r in top])) if top else None,
    mean_spread_top=spread(top),
    mean_spread_rest=spread(rest),
    ev=model.logger.name_to_value.get("train/explained_variance"),
)
print(json.dumps(out))
