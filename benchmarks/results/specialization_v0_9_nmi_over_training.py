"""NMI(acting primitive; context) over training on the two-context task (specialization_v0_9_nmi_over_training.json).

Run with 0.8's ``competition`` preset (the balance over the batch): 10 ``learn`` calls of 10k frames (the linear
schedules restart in each call), 8 evaluation episodes after each; optionally some attributes set from a frame on.
``benchmarks/specialization.py --curve N`` does this in one ``learn`` since.

    python specialization_v0_9_nmi_over_training.py SEED OUT.json [FRAME '{"balance_coef": 0.0}']
"""

import copy
import importlib.util
import json
import os
import sys

import torch as th
from stable_baselines3.common.env_util import make_vec_env

import sb3_primitives
from sb3_primitives.presets import preset

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("specialization", os.path.join(HERE, "..", "specialization.py"))
assert spec is not None and spec.loader is not None
S = importlib.util.module_from_spec(spec)
sys.modules["specialization"] = S
spec.loader.exec_module(S)

seed, out = int(sys.argv[1]), sys.argv[2]
switch_at = int(sys.argv[3]) if len(sys.argv) > 3 else -1
switch = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
task = copy.deepcopy(S.TASKS["twocontext"])
task["eval_episodes"] = 8
_, kwargs = S.model_kwargs(task, dict(preset("competition", dict(n_primitives=2)), balance_horizon=1))  # 0.8's preset
th.set_num_threads(1)
model = sb3_primitives.PPO("MlpPolicy", make_vec_env(task["env"], n_envs=task["n_envs"], seed=seed), seed=seed, **kwargs)
rows = []
for i in range(10):
    if model.num_timesteps >= switch_at >= 0:
        for key, value in switch.items():
            setattr(model, key, value)
    model.learn(10_000, reset_num_timesteps=i == 0)
    result = S.evaluate_specialization(model, task, seed)
    keys = ("return", "max_alpha", "coherence", "nmi_context", "least_used")
    rows.append(dict(frames=model.num_timesteps, **{key: result[key] for key in keys}))
    print(json.dumps(rows[-1]), flush=True)
    with open(out, "w") as f:
        json.dump(rows, f)
