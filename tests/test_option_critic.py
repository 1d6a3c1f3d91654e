"""OptionCriticPPO (PPOC): option switching, the PPO ratio, save / load, predict with the option state, checks, learning."""

import importlib.util
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvBox, SimpleMultiObsEnv
from stable_baselines3.common.evaluation import evaluate_policy
from torch import nn

import sb3_primitives
from sb3_primitives.common.checks import OptionError
from sb3_primitives.option_critic import OptionCriticPolicy, OptionCriticPPO, option_usage_statistics

# the 2-goal Four-rooms task (its id is being renamed: the new one where registered, else the old one)
FOUR_ROOMS_ID = "Primitives-FourRooms2Goals-v0"
ACTION_ENVS: dict[str, Callable[[], gym.Env]] = {
    "discrete": lambda: IdentityEnv(4, ep_length=20),
    "box": lambda: IdentityEnvBox(eps=0.5, ep_length=20),
}
OPTION_POLICIES = ("softmax", "epsilon_greedy")


def four_rooms(n_envs: int = 2, seed: int = 0, max_steps: int = 40):
    return make_vec_env(FOUR_ROOMS_ID, n_envs=n_envs, seed=seed, env_kwargs=dict(max_steps=max_steps))


def small_model(env=None, **kwargs) -> OptionCriticPPO:
    params: dict[str, Any] = dict(n_steps=32, batch_size=32, n_epochs=2, learning_rate=3e-3, seed=0)
    params.update(kwargs)
    policy_kwargs = dict(n_options=3, net_arch=[16])
    policy_kwargs.update(params.pop("policy_kwargs", {}))
    return OptionCriticPPO("MlpPolicy", four_rooms() if env is None else env, policy_kwargs=policy_kwargs, **params)


def set_terminations(policy: OptionCriticPolicy, betas: list[float]) -> None:
    """Make beta_o(s) state-independent: zero last-layer weights of the termination net (index 1), bias logit(beta_o)."""
    head = policy.critic_head
    with th.no_grad():
        head.weight[1].zero_()
        head.bias[1].copy_(th.logit(th.tensor(betas).clamp(1e-12, 1 - 1e-12)))


def collect(model: OptionCriticPPO) -> None:
    """One rollout without the update (the buffer keeps its (n_steps, n_envs) layout, as callbacks see it)."""
    _, callback = model._setup_learn(model.n_steps * model.n_envs, callback=None)
    assert model.env is not None
    assert model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)


# ------------------------------------------------------------------------------- termination and option switching
def test_act_terminates_only_where_beta_fires():
    model = small_model()
    policy = model.policy
    set_terminations(policy, [0.0, 1.0, 0.0])
    obs = th.as_tensor(np.stack([model.env.observation_space.sample() for _ in range(4)]))
    previous = th.tensor([0, 1, 2, 1])
    starts = th.tensor([False, False, False, True])
    for deterministic in (False, True):
        step = policy.act(obs, previous, starts, deterministic=deterministic)
        assert step.terminated.tolist() == [False, True, False, False]  # an episode start is a draw, not a termination
        assert step.redrawn.tolist() == [False, True, False, True]
        assert step.options[0].item() == 0 and step.options[2].item() == 2  # kept: their beta is 0
        assert step.beta_previous.tolist() == pytest.approx([0.0, 1.0, 0.0, 0.0])  # 0 where nothing continues


def test_option_kept_until_termination_and_redrawn_at_episode_start():
    model = small_model(n_steps=200)
    collect(model)
    buffer = model.rollout_buffer
    chosen, prev, starts = buffer.chosen, buffer.previous_options, buffer.episode_starts.astype(bool)
    redrawn, terminated = buffer.redrawn.astype(bool), buffer.terminated
    assert chosen.shape == (200, 2) and chosen.dtype == np.int64
    assert starts.any() and terminated.any() and (~redrawn).any()
    assert (redrawn == (terminated | starts)).all()
    assert not (terminated & starts).any()
    assert (prev[starts] == -1).all()
    assert (prev[1:][~starts[1:]] == chosen[:-1][~starts[1:]]).all()  # the previous option is the last step's
    kept = ~redrawn[1:]
    assert (chosen[1:][kept] == chosen[:-1][kept]).all()  # no draw: the option stays


def test_beta_zero_never_switches_beta_one_always_redraws():
    env = four_rooms(max_steps=25)
    for betas, always in (([0.0] * 3, False), ([1.0] * 3, True)):
        model = small_model(env=env, learning_rate=0.0, n_steps=100)
        set_terminations(model.policy, betas)
        collect(model)
        buffer = model.rollout_buffer
        starts = buffer.episode_starts.astype(bool)
        if always:
            assert buffer.redrawn.all() and buffer.terminated[~starts].all()
        else:
            assert not buffer.terminated.any() and (buffer.redrawn.astype(bool) == starts).all()
            # one option per episode
            for env_index in range(2):
                episode = np.cumsum(starts[:, env_index])
                for e in np.unique(episode):
                    assert len(np.unique(buffer.chosen[episode == e, env_index])) == 1


def test_predict_keeps_option_until_termination():
    model = small_model()
    set_terminations(model.policy, [0.0, 0.0, 0.0])
    obs = model.env.reset()
    _, state = model.predict(obs, deterministic=False)
    for _ in range(10):
        obs, _, _, _ = model.env.step(model.predict(obs, state=state)[0])
        _, new_state = model.predict(obs, state=state, episode_start=np.zeros(2, dtype=bool))
        assert (new_state[0] == state[0]).all()
    set_terminations(model.policy, [1.0, 1.0, 1.0])
    seen = {tuple(model.predict(obs, state=state)[1][0]) for _ in range(30)}
    assert len(seen) > 1  # every step terminates and re-draws


# ------------------------------------------------------------------------------------------ the update
@pytest.mark.parametrize("option_policy", OPTION_POLICIES)
@pytest.mark.parametrize("action_kind", list(ACTION_ENVS))
def test_ratio_is_one_at_zero_lr(option_policy: str, action_kind: str):
    model = OptionCriticPPO(
        "MlpPolicy",
        ACTION_ENVS[action_kind](),
        learning_rate=0.0,
        n_steps=64,
        batch_size=32,
        n_epochs=2,
        seed=1,
        policy_kwargs=dict(n_options=3, option_policy=option_policy, net_arch=[16]),
    )
    model.learn(64)
    values = model.logger.name_to_value
    assert values["train/clip_fraction"] == 0.0
    assert abs(values["train/approx_kl"]) < 1e-6
    if option_policy == "softmax":
        assert values["train/option_clip_fraction"] == 0.0
    batch = next(model.rollout_buffer.get(64))
    actions = batch.actions.long().flatten() if action_kind == "discrete" else batch.actions
    with th.no_grad():
        log_prob, _, q_chosen, _, option_log_prob, _ = model.policy.evaluate(
            batch.observations, actions, batch.chosen, batch.previous_options
        )
        other = model.policy.evaluate(batch.observations, actions, (batch.chosen + 1) % 3, batch.previous_options)[0]
    th.testing.assert_close(log_prob, batch.old_log_prob, rtol=0, atol=1e-5)
    th.testing.assert_close(q_chosen, batch.old_values, rtol=0, atol=1e-5)
    drawn = batch.redrawn.bool()
    th.testing.assert_close(option_log_prob[drawn], batch.old_option_log_prob[drawn], rtol=0, atol=1e-5)
    assert (other - batch.old_log_prob).abs().max() > 1e-4  # the stored option is what makes it exact


@pytest.mark.parametrize("option_value", ["sampled", "expected"])
def test_bootstrap_values_and_deliberation_cost(option_value: str):
    cost = 0.05
    model = small_model(learning_rate=0.0, n_steps=64, option_value=option_value, deliberation_cost=cost, termination_reg=0.01)
    model.learn(64)
    buffer = model.rollout_buffer  # flattened by get(): (n_envs * n_steps, 1), env-major
    shape = (model.n_envs, model.n_steps)
    values, next_values = buffer.values.reshape(shape), buffer.next_values.reshape(shape)
    terminated = buffer.terminated.reshape(shape)
    starts = buffer.episode_starts.T.astype(bool)  # SB3 does not flatten this field
    obs = np.asarray(buffer.observations).reshape(*shape, -1)
    prev = buffer.previous_options.reshape(shape)
    chosen = buffer.chosen.reshape(shape)
    with th.no_grad():
        out = model.policy.outputs(th.as_tensor(obs.reshape(-1, obs.shape[-1])))
        u = model.policy.continuation_values(
            th.as_tensor(obs.reshape(-1, obs.shape[-1])), th.as_tensor(prev.clip(0)).flatten(), cost
        )
        v = model.policy.state_values(out).reshape(shape).numpy()
        q = out.q_values.reshape(*shape, -1).numpy()
    u_values = u.reshape(shape).numpy()
    later = ~starts[:, 1:]
    if option_value == "sampled":
        expected = values[:, 1:] - cost * terminated[:, 1:]
    else:
        expected = u_values[:, 1:]
    np.testing.assert_allclose(next_values[:, :-1][later], expected[later], atol=1e-5)
    # the termination advantage: Q(s, o_prev) - V(s) + xi + c on the steps that continue an option
    q_prev = np.take_along_axis(q, prev.clip(0)[..., None], -1)[..., 0]
    np.testing.assert_allclose(
        buffer.termination_advantages.reshape(shape)[~starts], (q_prev - v + 0.01 + cost)[~starts], atol=1e-5
    )
    np.testing.assert_allclose(values, np.take_along_axis(q, chosen[..., None], -1)[..., 0], atol=1e-5)


@pytest.mark.parametrize("option_advantage", ["critic", "return"])
def test_option_advantages(option_advantage: str):
    model = small_model(learning_rate=0.0, option_advantage=option_advantage)
    model.learn(32)
    buffer = model.rollout_buffer
    base = buffer.values if option_advantage == "critic" else buffer.returns
    np.testing.assert_allclose(buffer.option_advantages, base - buffer.state_values, atol=1e-6)


def test_termination_regularizer_lengthens_options():
    """A large xi makes terminating costly: the termination probability falls during training."""
    model = small_model(termination_reg=1.0, n_steps=64, learning_rate=1e-2)
    model.learn(64 * 2 * 5)
    assert model.logger.name_to_value["train/termination_prob"] < 0.2  # starts near 0.5 (sigmoid(0))


# ---------------------------------------------------------------------------------------- spaces
def test_box_actions_and_dict_observations():
    model = OptionCriticPPO("MlpPolicy", IdentityEnvBox(eps=0.5, ep_length=10), n_steps=16, batch_size=16, n_epochs=1)
    model.learn(32)
    assert model.policy.log_std.shape == (4, 1)
    assert np.all(np.abs(model.predict(np.zeros(1, dtype=np.float32))[0]) <= 1.0)
    model = OptionCriticPPO(
        "MultiInputPolicy",
        SimpleMultiObsEnv(random_start=False),
        n_steps=16,
        batch_size=16,
        n_epochs=1,
        policy_kwargs=dict(n_options=2),
    )
    model.learn(32)
    assert model.rollout_buffer.chosen.shape == (16, 1)


def test_unsupported_action_space_rejected():
    from stable_baselines3.common.envs import IdentityEnvMultiBinary, IdentityEnvMultiDiscrete

    # an OptionError (ValueError and TypeError) naming the argument, not SB3's bare assert (gone under python -O)
    with pytest.raises(OptionError, match=r"action_space must be a gymnasium Discrete or Box space .* got MultiDiscrete"):
        OptionCriticPPO("MlpPolicy", IdentityEnvMultiDiscrete(3))
    with pytest.raises(OptionError, match=r"action_space must be .* got MultiBinary"):
        OptionCriticPPO("MlpPolicy", IdentityEnvMultiBinary(3), _init_setup_model=False)  # before the policy is built


# ---------------------------------------------------------------------------------------- predict, save / load
def test_predict():
    model = small_model()
    obs = model.env.reset()
    actions, state = model.predict(obs)
    assert actions.shape == (2,) and isinstance(state, tuple) and state[0].shape == (2,)
    assert ((state[0] >= 0) & (state[0] < 3)).all()
    single, single_state = model.predict(obs[0], state=(state[0][:1],), episode_start=np.array([True]))
    assert np.shape(single) == () and single_state[0].shape == (1,)
    mean, _ = evaluate_policy(model, four_rooms(n_envs=1, seed=3), n_eval_episodes=2)
    assert 0.0 <= mean <= 1.0
    with pytest.raises(OptionError, match="state"):
        model.predict(obs, state=(np.array([0, 7]),))
    with pytest.raises(OptionError, match="state"):
        model.predict(obs, state=np.array([0, 1]))


def test_save_load(tmp_path):
    model = small_model()
    model.learn(64)
    path = tmp_path / "ppoc.zip"
    model.save(path)
    loaded = OptionCriticPPO.load(path, env=four_rooms(seed=1))
    assert loaded.n_options == 3 and loaded.policy.option_policy == "softmax"
    for name, tensor in model.policy.state_dict().items():
        th.testing.assert_close(tensor, loaded.policy.state_dict()[name])
    env = four_rooms(seed=7)
    obs = env.reset()
    state_a = state_b = None
    starts = np.ones(2, dtype=bool)
    for _ in range(20):
        actions_a, state_a = model.predict(obs, state=state_a, episode_start=starts, deterministic=True)
        actions_b, state_b = loaded.predict(obs, state=state_b, episode_start=starts, deterministic=True)
        np.testing.assert_array_equal(actions_a, actions_b)
        np.testing.assert_array_equal(state_a[0], state_b[0])
        obs, _, starts, _ = env.step(actions_a)
    loaded.learn(64)  # training goes on after loading


# ---------------------------------------------------------------------------------------- checks
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(termination_reg="0.01"), "termination_reg"),
        (dict(deliberation_cost=-0.1), "deliberation_cost"),
        (dict(option_value="mean"), "option_value"),
        (dict(option_advantage="gae"), "option_advantage"),
        (dict(batch_size=1), "batch_size"),
        (dict(n_epochs=0), "n_epochs"),
        (dict(clip_range=0.0), "clip_range"),
        (dict(gamma=1.5), "gamma"),
        (dict(target_kl=0.0), "target_kl"),
        (dict(normalize_advantage=1), "normalize_advantage"),
        (dict(policy_kwargs=dict(n_options=0)), "n_options"),
        (dict(policy_kwargs=dict(option_policy="greedy")), "option_policy"),
        (dict(policy_kwargs=dict(option_epsilon=1.5)), "option_epsilon"),
        (dict(policy_kwargs=dict(net_arch=dict(pi=[16], beta=[16]))), "net_arch"),
        (dict(policy_kwargs=dict(net_arch=[0])), "net_arch"),
    ],
)
def test_bad_arguments_rejected(kwargs, match):
    with pytest.raises(OptionError, match=match):
        small_model(**kwargs)


# ---------------------------------------------------------------------------------------- usage statistics
def test_option_usage_statistics():
    chosen = np.array([[0, 1], [0, 1], [2, 1], [2, 0]])
    redrawn = np.array([[1, 0], [0, 0], [1, 0], [0, 1]])
    stats = option_usage_statistics(chosen, redrawn, n_options=4)
    assert stats["usage_0"] == pytest.approx(3 / 8) and stats["usage_1"] == pytest.approx(3 / 8)
    assert stats["usage_2"] == pytest.approx(2 / 8) and stats["usage_3"] == 0.0
    # executions: draws (3) + env 1 continues an option at step 0 (1) -> 8 steps / 4
    assert stats["mean_duration"] == pytest.approx(2.0)
    assert stats["redraw_rate"] == pytest.approx(3 / 8)
    model = small_model()
    model.learn(64)  # the buffer is flattened by the update: both layouts give the same numbers
    flat = option_usage_statistics(model.rollout_buffer)
    shape = (model.n_envs, model.n_steps)
    arrays = option_usage_statistics(
        model.rollout_buffer.chosen.reshape(shape).T, model.rollout_buffer.redrawn.reshape(shape).T, 3
    )
    assert flat == pytest.approx(arrays)
    assert sum(flat[f"usage_{k}"] for k in range(3)) == pytest.approx(1.0)
    assert model.logger.name_to_value["options/mean_duration"] >= 1.0
    with pytest.raises(TypeError, match="redrawn"):
        option_usage_statistics(chosen)


# ---------------------------------------------------------------------------------------- learning
@pytest.mark.slow
def test_learns_four_rooms():
    env = make_vec_env(FOUR_ROOMS_ID, n_envs=8, seed=0)
    model = OptionCriticPPO(
        "MlpPolicy",
        env,
        n_steps=128,
        batch_size=256,
        n_epochs=4,
        learning_rate=1e-3,
        ent_coef=0.01,
        seed=0,
        policy_kwargs=dict(n_options=4),
    )
    model.learn(20_000)
    eval_env = make_vec_env(FOUR_ROOMS_ID, n_envs=4, seed=123)
    # acting as in training (the paper's metric; seeds 0-3 give 0.93-1.0 at this budget)
    episode_rewards, _ = evaluate_policy(model, eval_env, n_eval_episodes=40, return_episode_rewards=True, deterministic=False)
    assert np.mean(episode_rewards) >= 0.8  # success rate (reward 1 at the goal)


# ---------------------------------------------------------------------------------------- the packaged yaml
HYPERPARAMS = Path(sb3_primitives.__file__).parent / "hyperparams" / "option_critic_ppo.yml"
with open(HYPERPARAMS) as _file:
    YAML_ENTRIES = yaml.safe_load(_file)
# the AntMaze entries need the optional robotics extra (gymnasium-robotics, mujoco)
YAML_IDS = [i for i in YAML_ENTRIES if "Ant" not in i or importlib.util.find_spec("gymnasium_robotics") is not None]


def test_yaml_covers_the_paper_tasks():
    from sb3_primitives.envs import ENV_IDS

    assert set(ENV_IDS) <= set(YAML_ENTRIES)


@pytest.mark.filterwarnings("ignore:this Four-rooms id is deprecated:FutureWarning")  # the old ids' entries
@pytest.mark.parametrize("env_id", YAML_IDS)
def test_yaml_entry_builds_model(env_id: str):
    """Every entry builds its model (rl-zoo3's conversions: policy_kwargs eval'ed with nn, lin_ schedules) and acts."""
    kwargs = dict(YAML_ENTRIES[env_id])
    for key in ("n_envs", "n_timesteps"):
        assert kwargs.pop(key) >= 1
    policy = kwargs.pop("policy")
    kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"nn": nn})
    for key, value in kwargs.items():
        if isinstance(value, str) and value.startswith("lin_"):
            kwargs[key] = lambda progress, start=float(value[4:]): progress * start
    env = make_vec_env(env_id, n_envs=2, seed=0)
    try:
        model = OptionCriticPPO(policy, env, device="cpu", **kwargs)
        assert model.n_options == kwargs["policy_kwargs"]["n_options"]
        actions, state = model.predict(env.reset())  # type: ignore[arg-type]
        assert state is not None and state[0].shape == (2,)
        assert env.action_space.contains(actions[0])
    finally:
        env.close()


# ---------------------------------------------------------------------------------------- the example
def test_example_smoke(tmp_path):
    """examples/option_critic_fourrooms.py runs end to end (``--smoke``) and reports both methods."""
    import json
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parent.parent
    out = tmp_path / "oc.json"
    proc = subprocess.run(
        [sys.executable, str(root / "examples" / "option_critic_fourrooms.py"), "--smoke", "--seeds", "0", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, OMP_NUM_THREADS="1"),
        cwd=root,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert {run["method"] for run in report["runs"]} == {"option_critic", "ppo"}
    option_critic = next(run for run in report["runs"] if run["method"] == "option_critic")
    assert option_critic["switched_at"] is not None and len(option_critic["usage"]) == 4


def test_usage_callback(tmp_path):
    """The package's usage callback records option usage and durations per rollout (primitive_usage.jsonl)."""
    from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
    from sb3_primitives.analysis.usage import load_usage

    model = small_model(n_steps=32)
    callback = PrimitiveUsageCallback(log_dir=str(tmp_path))
    model.learn(128, callback=callback)  # 2 envs x 32 steps per rollout: 2 rollouts
    records = load_usage(str(tmp_path / "primitive_usage.jsonl"))
    assert len(records) == 2 and all(r["phase"] == "train" for r in records)
    n_options = model.policy.n_options
    assert sum(records[-1][f"usage_{k}"] for k in range(n_options)) == pytest.approx(1.0)
    assert records[-1]["mean_duration"] >= 1.0
