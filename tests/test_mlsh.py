"""MLSHPPO (sb3_primitives.mlsh): schedule, two-level buffer, predict state, save/load, task interface."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from sb3_primitives.common.checks import OptionError
from sb3_primitives.envs.bandits import MovingBanditsEnv
from sb3_primitives.mlsh import (
    MLSHPPO,
    BalancedTasks,
    FixedTask,
    MLSHPolicy,
    MLSHRolloutBuffer,
    UniformTasks,
    env_num_tasks,
    subpolicy_usage_statistics,
)


def _bandits(n_envs: int = 2, seed: int = 0, **kwargs: Any) -> VecEnv:
    return make_vec_env(MovingBanditsEnv, n_envs=n_envs, seed=seed, env_kwargs=kwargs)


def _model(env: VecEnv | None = None, **kwargs: Any) -> MLSHPPO:
    params: dict[str, Any] = dict(
        n_steps=10, batch_size=10, master_batch_size=4, n_epochs=2, macro_duration=5, warmup_time=1, train_time=1
    )
    params.update(kwargs)
    params.setdefault("policy_kwargs", dict(n_subpolicies=3, net_arch=[16], master_net_arch=[16]))
    return MLSHPPO("MlpPolicy", env if env is not None else _bandits(), seed=0, **params)


def _flat(params) -> th.Tensor:
    return th.cat([p.detach().reshape(-1).clone() for p in params])


def _force_master_counter(policy: MLSHPolicy) -> list[int]:
    """Make the master choose ``call_index % K`` at every call (deterministic), so a re-choice is visible."""
    calls: list[int] = []
    original = policy.master_forward

    def master_forward(obs):
        logits, values = original(obs)
        forced = th.full_like(logits, -100.0)
        forced[:, len(calls) % policy.n_subpolicies] = 100.0
        calls.append(len(calls))
        return forced, values

    policy.master_forward = master_forward  # type: ignore[method-assign]
    return calls


def test_predict_holds_subpolicy_for_macro_duration():
    model = _model(macro_duration=2)
    _force_master_counter(model.policy)
    obs = model.env.reset()
    state, chosen = None, []
    for step in range(5):
        _, state = model.predict(obs, state=state, episode_start=np.zeros(2, dtype=bool), deterministic=True)
        chosen.append(state[0].copy())
        assert (state[1] == (1 if step % 2 == 0 else 0)).all()  # steps the sub-policy still acts
    # K = 3, a choice at steps 0, 2, 4 (call index % 3 = 0, 2, 1), held in between
    assert [int(c[0]) for c in chosen] == [0, 0, 2, 2, 1]
    # an episode start forces a choice in that env only (call 5: 5 % 3 = 2)
    _, state = model.predict(obs, state=state, episode_start=np.array([True, False]), deterministic=True)
    assert state[0].tolist() == [2, 1] and state[1].tolist() == [1, 0]
    # no state: every env chooses now
    _, state = model.predict(obs, deterministic=True)
    assert state[1].tolist() == [1, 1]


@pytest.mark.filterwarnings("ignore:n_steps=20 is not a multiple")
def test_rollout_decisions_at_boundaries_and_episode_starts():
    env = _bandits(n_envs=2, max_steps=7)  # episodes not aligned with the macro steps
    model = _model(env, n_steps=20, macro_duration=3)
    model.learn(20 * 2)
    buffer = model.rollout_buffer
    # after train() the fields are flattened: rebuild (n_steps, n_envs) from a fresh rollout instead
    model._task_iteration = 0
    model.collect_rollouts(model.env, model._init_callback(None), buffer, n_rollout_steps=20)
    starts, decisions, chosen = buffer.episode_starts > 0, buffer.decisions, buffer.chosen
    assert chosen.shape == (20, 2) and chosen.dtype == np.int64
    for e in range(2):
        since = None
        for t in range(20):
            expected = t == 0 or starts[t, e] or since == 3
            assert decisions[t, e] == expected, (t, e)
            since = 1 if expected else since + 1
            if not expected:
                assert chosen[t, e] == chosen[t - 1, e]


def test_master_reset_per_task():
    model = _model(warmup_time=1, train_time=1)
    resets = []
    original = model.policy.reset_master

    def reset_master():
        resets.append(_flat(model.policy.master_parameters()))
        original()

    model.policy.reset_master = reset_master
    model.learn_tasks(3)
    assert model.task_index == 2 and len(resets) == 3
    # the master was trained within each task and re-initialised at the next one
    trained = _flat(model.policy.master_parameters())
    model.start_task()
    fresh = _flat(model.policy.master_parameters())
    assert not th.allclose(trained, fresh)
    assert len(model.policy.master_optimizer.state) == 0  # a fresh optimizer too


def test_warmup_updates_only_master():
    model = _model(warmup_time=2, train_time=1)
    sub0, master0 = _flat(model.policy.subpolicy_parameters()), _flat(model.policy.master_parameters())
    model.learn(2 * model.n_steps * model.n_envs)  # the two warm-up updates
    assert model.in_warmup is False
    assert th.equal(_flat(model.policy.subpolicy_parameters()), sub0)
    assert not th.equal(_flat(model.policy.master_parameters()), master0)
    assert len(model.policy.sub_optimizer.state) == 0
    model.learn(model.n_steps * model.n_envs, reset_num_timesteps=False)  # the joint update
    assert not th.equal(_flat(model.policy.subpolicy_parameters()), sub0)


@pytest.mark.parametrize("env_id", ["bandits", "Pendulum-v1"])
def test_ppo_ratio_is_one_at_lr_zero(env_id):
    env = _bandits() if env_id == "bandits" else make_vec_env(env_id, n_envs=2, seed=0)
    model = _model(env, learning_rate=0.0, master_learning_rate=0.0, warmup_time=0, train_time=1)
    before = _flat(model.policy.subpolicy_parameters())
    model.learn(model.n_steps * model.n_envs)
    assert model.last_ratio_deviation["master"] == pytest.approx(0.0, abs=1e-6)
    assert model.last_ratio_deviation["subpolicies"] == pytest.approx(0.0, abs=1e-6)
    # the master was re-initialised at the task start, the sub-policies are unchanged at lr 0
    assert th.equal(_flat(model.policy.subpolicy_parameters()), before)


def test_master_gae_over_decisions():
    space = gym.spaces.Box(0, 1, (1,))
    buffer = MLSHRolloutBuffer(4, space, gym.spaces.Discrete(2), "cpu", n_envs=1, master_gamma=0.5, master_gae_lambda=1.0)
    for t, (reward, decided, value) in enumerate([(1.0, 1, 2.0), (0.0, 0, 0.0), (1.0, 1, 4.0), (1.0, 0, 0.0)]):
        buffer.add(
            np.zeros((1, 1)), np.zeros((1, 1)), np.array([reward]), np.array([t == 0]), th.zeros(1), th.zeros(1),
            chosen=th.zeros(1), decision=th.tensor([bool(decided)]), master_value=th.tensor([value]),
            master_log_prob=th.zeros(1), master_reward=np.array([reward]),
        )  # fmt: skip
    buffer.compute_master_returns_and_advantage(th.tensor([8.0]), np.array([False]))
    # decision 2: R = 1 + 1 = 2, A = 2 + 0.5 * 8 - 4 = 2; decision 0: R = 1 + 0, A = 1 + 0.5 * 4 - 2 + 0.5 * 2 = 2
    assert buffer.master_advantages[:, 0].tolist() == [2.0, 0.0, 2.0, 0.0]
    assert buffer.master_returns[:, 0].tolist() == [4.0, 0.0, 6.0, 0.0]


def test_save_load(tmp_path):
    model = _model()
    model.learn_tasks(1)
    obs = model.env.reset()
    actions, state = model.predict(obs, deterministic=True)
    path = tmp_path / "mlsh.zip"
    model.save(path)
    loaded = MLSHPPO.load(path, env=_bandits())
    for a, b in zip(model.policy.state_dict().values(), loaded.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)
    assert loaded.macro_duration == model.macro_duration and loaded.policy.n_subpolicies == 3
    loaded_actions, loaded_state = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, loaded_actions)
    for a, b in zip(state, loaded_state, strict=True):
        np.testing.assert_array_equal(a, b)
    for _ in range(7):  # the held sub-policies stay identical too
        actions, state = model.predict(obs, state=state, deterministic=True)
        loaded_actions, loaded_state = loaded.predict(obs, state=loaded_state, deterministic=True)
        np.testing.assert_array_equal(actions, loaded_actions)
    loaded.learn_tasks(1)  # both optimizers were restored and training goes on
    without_env = MLSHPPO.load(path)  # as SB3: loadable without an env, to predict
    np.testing.assert_array_equal(without_env.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(macro_duration=0), "macro_duration"),
        (dict(warmup_time=-1), "warmup_time"),
        (dict(warmup_time=0, train_time=0), "warmup_time \\+ train_time"),
        (dict(master_random_prob=1.5), "master_random_prob"),
        (dict(subpolicy_weighting="sum"), "subpolicy_weighting"),
        (dict(master_learning_rate=-1.0), "master_learning_rate"),
        (dict(batch_size=1), "batch_size"),
        (dict(task_distribution="uniform"), "task_distribution"),
        (dict(policy_kwargs=dict(n_subpolicies=0)), "n_subpolicies"),
        (dict(policy_kwargs=dict(macro_duration=3)), "macro_duration"),
        (dict(policy_kwargs=dict(net_arch=[16, -1])), "net_arch"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(OptionError, match=match):
        _model(**kwargs)


def test_bad_predict_state_and_spaces():
    model = _model()
    obs = model.env.reset()
    with pytest.raises(OptionError, match="state"):
        model.predict(obs, state=(np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)))
    with pytest.raises(OptionError, match="chosen"):
        model.predict(obs, state=(np.array([0, 5]), np.zeros(2, dtype=np.int64)))
    dict_env = make_vec_env(
        lambda: gym.wrappers.TransformObservation(
            MovingBanditsEnv(), lambda o: {"x": o}, gym.spaces.Dict({"x": MovingBanditsEnv().observation_space})
        )
    )
    with pytest.raises(OptionError, match="Dict"):
        MLSHPPO("MlpPolicy", dict_env)
    with pytest.warns(UserWarning, match="multiple of macro_duration"):
        _model(n_steps=12)


class _ActionSpaceEnv(gym.Env):
    """Random Box observations; records each action the env is given (episodes of 8 steps)."""

    def __init__(self, action_space: gym.spaces.Space):
        self.observation_space = gym.spaces.Box(-1, 1, (3,), dtype=np.float32)
        self.action_space, self.actions, self.t = action_space, [], 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self.actions.append(np.asarray(action))
        self.t += 1
        return self.observation_space.sample(), float(self.np_random.random()), False, self.t >= 8, {}


@pytest.mark.parametrize(
    "action_space",
    [gym.spaces.MultiBinary(3), gym.spaces.Box(-1, 1, (2, 3), dtype=np.float32)],
    ids=["MultiBinary", "Box2D"],
)
def test_multibinary_and_2d_box_actions(action_space):
    """MultiBinary actions (stored as int8) reach the Bernoulli log-prob as floats, and a 2-D Box's flattened Gaussian
    sample reaches the env in the action shape (it crashed on both, or stepped with a flat action)."""
    env = _ActionSpaceEnv(action_space)
    model = _model(make_vec_env(lambda: env, n_envs=1), n_steps=8, batch_size=4, master_batch_size=2, macro_duration=4)
    before = _flat(model.policy.subpolicy_parameters())
    model.learn(16)  # the master-only warm-up, then a joint update
    assert not th.equal(before, _flat(model.policy.subpolicy_parameters()))
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    assert all(a.shape == action_space.shape and action_space.contains(a.astype(action_space.dtype)) for a in env.actions)
    actions, _ = model.predict(np.zeros((2, 3), dtype=np.float32), deterministic=True)
    assert actions.shape == (2, *action_space.shape)


def test_bandits_task_interface():
    env = MovingBanditsEnv(task=1)
    assert env.num_tasks == 2
    points = []
    for seed in range(5):
        _, info = env.reset(seed=seed)
        assert info["correct_point"] == 1 and env.correct == 1
        points.append(env.points.copy())
    assert not np.allclose(points[0], points[1])  # positions still drawn per episode
    env.set_task(None)
    assert {MovingBanditsEnv().reset(seed=s)[1]["correct_point"] for s in range(20)} == {0, 1}
    # default draws unchanged by the task interface: the same seed gives the same points with or without a task
    a, b = MovingBanditsEnv(), MovingBanditsEnv(task=0)
    a.reset(seed=3), b.reset(seed=3)
    np.testing.assert_array_equal(a.points, b.points)
    with pytest.raises(OptionError, match="task"):
        env.set_task(2)
    vec = _bandits(n_envs=3)
    assert env_num_tasks(vec) == 2
    rng = np.random.default_rng(0)
    task = UniformTasks()(vec, rng)
    assert vec.get_attr("task") == [task] * 3
    assert FixedTask(0)(vec, rng) == 0 and vec.get_attr("task") == [0] * 3
    with pytest.raises(OptionError, match="tasks"):
        UniformTasks(tasks=[5])(vec, rng)


def test_antmaze_task_interface():
    pytest.importorskip("gymnasium_robotics")
    from sb3_primitives.envs.antmaze import AntCrossMazeEnv

    env = AntCrossMazeEnv(num_goals=3, task=2)
    assert env.num_tasks == 3
    for seed in range(3):
        env.reset(seed=seed)
        np.testing.assert_allclose(env.goal, env.goals[2])
    with pytest.raises(OptionError, match="task"):
        env.set_task(3)
    env.close()


def test_subpolicy_usage_statistics():
    chosen = np.array([[0, 1], [0, 1], [1, 1], [1, 0]])
    decisions = np.array([[True, True], [False, False], [True, False], [False, True]])
    stats = subpolicy_usage_statistics(chosen, 2, decisions)
    assert stats["usage_0"] == 0.375 and stats["usage_1"] == 0.625
    assert stats["usage_entropy"] == pytest.approx(-(0.375 * np.log(0.375) + 0.625 * np.log(0.625)))
    assert stats["decision_rate"] == 0.5 and stats["switch_rate"] == 1.0  # both later choices switched
    assert all(isinstance(v, float) for v in stats.values())
    with pytest.raises(ValueError, match="chosen"):
        subpolicy_usage_statistics(np.array([0, 2]), 2)


def test_learning_fixed_task():
    """A single sub-policy on one fixed task learns like PPO (seeded; deterministic return measured 28.3 / 50 at
    16k steps; a random policy gets ~1)."""
    env = _bandits(n_envs=16, task=0)
    model = MLSHPPO(
        "MlpPolicy", env, n_steps=50, batch_size=200, learning_rate=1e-3, warmup_time=0, train_time=1000,
        master_random_prob=0.0, task_distribution=FixedTask(0), seed=0,
        policy_kwargs=dict(n_subpolicies=1, net_arch=[64, 64]),
    )  # fmt: skip
    model.learn(16_000)
    eval_env = _bandits(n_envs=10, seed=1000, task=0)
    obs, state, starts = eval_env.reset(), None, np.ones(10, dtype=bool)
    total = np.zeros(10)
    for _ in range(50):  # one episode per env
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=True)
        obs, rewards, starts, _ = eval_env.step(actions)
        total += rewards
    assert starts.all() and total.mean() > 14.0


def test_usage_callback(tmp_path):
    """The package's usage callback records sub-policy usage and the decision / switch rates per rollout."""
    from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
    from sb3_primitives.analysis.usage import load_usage

    model = _model()
    callback = PrimitiveUsageCallback(log_dir=str(tmp_path))
    model.learn(40, callback=callback)  # 2 envs x 10 steps per rollout
    records = load_usage(str(tmp_path / "primitive_usage.jsonl"))
    assert len(records) == 2 and all(r["phase"] == "train" for r in records)
    assert sum(records[-1][f"usage_{k}"] for k in range(3)) == pytest.approx(1.0)
    assert 0.0 < records[-1]["decision_rate"] <= 1.0


# --- task groups (n_task_groups = G > 1: MLSH's concurrent groups of workers) ----------------------------------------
class _CyclingTasks:
    """Task ``calls % 2`` for the envs ``indices``; records the calls."""

    def __init__(self) -> None:
        self.calls: list[list[int] | None] = []

    def __call__(self, env: VecEnv, rng: np.random.Generator, indices: list[int] | None = None) -> int:
        task = len(self.calls) % 2
        self.calls.append(indices)
        env.env_method("set_task", task, indices=indices)
        return task


def _group_model(n_envs: int = 4, **kwargs: Any) -> MLSHPPO:
    return _model(_bandits(n_envs=n_envs), n_task_groups=2, **kwargs)


@pytest.mark.parametrize("n_task_groups", [1, 2])
def test_subpolicy_weighting(monkeypatch, n_task_groups):
    """``"share"`` scales each sub-policy's gradient by its share of the steps; ``"mean"`` (MLSH) does not."""
    import sb3_primitives.mlsh.mlsh as mlsh_module

    norms: dict[str, list[th.Tensor]] = {}
    original = mlsh_module._clip_per_subpolicy
    shares: dict[str, np.ndarray] = {}
    for weighting in ("mean", "share"):
        record = norms.setdefault(weighting, [])

        def clip(params: Any, n: int, max_norm: float, record: list[th.Tensor] = record) -> th.Tensor:
            out = original(params, n, max_norm)
            record.append(out)
            return out

        monkeypatch.setattr(mlsh_module, "_clip_per_subpolicy", clip)
        model = _model(
            _bandits(n_envs=4),
            warmup_time=0,
            train_time=1,
            batch_size=40,  # the whole rollout: one minibatch per epoch
            n_epochs=1,
            learning_rate=0.0,
            max_grad_norm=1e6,
            master_random_prob=0.0,
            n_task_groups=n_task_groups,
            subpolicy_weighting=weighting,
        )
        master_forward = model.policy.master_forward

        def forced(obs: Any, *args: Any, master_forward: Any = master_forward, **kwargs: Any) -> Any:
            logits, values = master_forward(obs, *args, **kwargs)
            picks = th.ones(len(logits), dtype=th.long)  # sub-policy 0 for the first row (env 0), 1 for the others
            picks[0] = 0
            return th.nn.functional.one_hot(picks, logits.shape[-1]) * 200.0 - 100.0, values

        model.policy.master_forward = forced  # type: ignore[method-assign]
        model.learn(model.n_steps * model.n_envs)
        chosen = model.rollout_buffer.chosen.reshape(-1).astype(np.int64)
        shares[weighting] = np.bincount(chosen, minlength=3) / len(chosen)
    np.testing.assert_array_equal(shares["mean"], shares["share"])  # the same rollout (lr 0, same seed)
    used = np.flatnonzero(shares["share"] > 0)
    assert len(used) > 1 and len(set(shares["share"][used].round(6))) > 1  # unequal usage, else this shows nothing
    mean, share = norms["mean"][-1].numpy(), norms["share"][-1].numpy()
    if n_task_groups == 1:  # share: the sub-policy's mean gradient times its share
        np.testing.assert_allclose(share, mean * shares["share"], rtol=1e-4)
    assert (share[used] < mean[used]).all() and (mean[used] > 0).all()


def test_task_groups_get_their_own_tasks():
    distribution = _CyclingTasks()
    model = _group_model(task_distribution=distribution)
    model.learn(model.n_steps * model.n_envs)
    assert distribution.calls == [[0, 1], [2, 3]]  # one draw per group, for the group's envs
    assert model.group_tasks == [0, 1] and model.env.get_attr("task") == [0, 0, 1, 1]
    assert model.rollout_buffer.env_groups.tolist() == [0, 0, 1, 1]
    with pytest.raises(OptionError, match="n_task_groups"):
        _model(_bandits(n_envs=3), n_task_groups=2)
    with pytest.raises(OptionError, match="n_masters"):
        _model(policy_kwargs=dict(n_masters=2))


@pytest.mark.parametrize("n_task_groups, num_points", [(4, 2), (3, 2), (6, 3)])
def test_balanced_tasks(n_task_groups, num_points):
    """Every task is held by floor(G / n) or ceil(G / n) groups at every rollout (UniformTasks: not always)."""
    from stable_baselines3.common.callbacks import BaseCallback

    def held_counts(distribution: Any) -> list[np.ndarray]:
        counts: list[np.ndarray] = []

        class Record(BaseCallback):
            def _on_step(self) -> bool:
                return True

            def _on_rollout_start(self) -> None:
                counts.append(np.bincount(np.asarray(self.model.group_tasks), minlength=num_points))

        env = _bandits(n_envs=2 * n_task_groups, num_points=num_points)
        model = _model(env, n_task_groups=n_task_groups, task_distribution=distribution, warmup_time=1, train_time=1)
        model.learn(8 * model.timesteps_per_task, callback=Record())
        assert model.env.get_attr("task") == np.repeat(model.group_tasks, 2).tolist()
        return counts

    low, high = n_task_groups // num_points, -(-n_task_groups // num_points)
    balanced = held_counts(BalancedTasks())
    assert len(balanced) == 16 * 1 and all(((c >= low) & (c <= high)).all() for c in balanced)
    uniform = held_counts(UniformTasks())
    assert not all(((c >= low) & (c <= high)).all() for c in uniform)  # what BalancedTasks is for
    # one group: the same draws as UniformTasks
    one = [_model(_bandits(), task_distribution=d) for d in (BalancedTasks(), UniformTasks())]
    for model in one:
        model.learn(4 * model.timesteps_per_task)
    assert one[0].current_task == one[1].current_task and one[0].task_index == one[1].task_index == 3


def test_task_groups_staggered_master_resets():
    model = _group_model(warmup_time=1, train_time=1)  # cycle of 2 rollouts; offsets 0 and 1
    resets: list[int | None] = []
    original = model.policy.reset_master

    def reset_master(group: int | None = None) -> None:
        resets.append(group)
        original(group)

    model.policy.reset_master = reset_master  # type: ignore[method-assign]
    rollout = model.n_steps * model.n_envs
    model.learn(rollout)
    assert resets == [0, 1] and model.group_iterations.tolist() == [1, 2]
    master0, master1 = _flat(model.policy.master_parameters(0)), _flat(model.policy.master_parameters(1))
    model.learn(rollout, reset_num_timesteps=False)  # group 1's cycle is over: only its master is re-initialised
    assert resets == [0, 1, 1] and model.group_iterations.tolist() == [2, 1]
    assert not th.equal(_flat(model.policy.master_parameters(0)), master0)  # trained, not reset
    model.learn(rollout, reset_num_timesteps=False)
    assert resets == [0, 1, 1, 0]
    # a group's reset leaves the other master and its optimizer state alone
    master1, state1 = _flat(model.policy.master_parameters(1)), len(model.policy.master_optimizer.state)
    model.start_task(group=0)
    assert th.equal(_flat(model.policy.master_parameters(1)), master1)
    assert len(model.policy.master_optimizer.state) == state1 // 2  # group 0's parameters have no state now
    assert all(p not in model.policy.master_optimizer.state for p in model.policy.master_parameters(0))


def test_task_groups_subpolicy_gradient_masked_by_phase():
    model = _group_model(warmup_time=4, train_time=1)  # offsets 0 and 2: both in warm-up for two updates
    sub0, masters = _flat(model.policy.subpolicy_parameters()), [_flat(model.policy.master_parameters(g)) for g in (0, 1)]
    rollout = model.n_steps * model.n_envs
    model.learn(2 * rollout)
    assert th.equal(_flat(model.policy.subpolicy_parameters()), sub0)
    assert all(not th.equal(_flat(model.policy.master_parameters(g)), masters[g]) for g in (0, 1))
    assert model.joint_groups().tolist() == [1] and not model.in_warmup
    seen: list[th.Tensor] = []
    original = model.rollout_buffer.get

    def get(*args: Any, **kwargs: Any) -> Any:
        for data in original(*args, **kwargs):
            seen.append(data.groups)
            yield data

    model.rollout_buffer.get = get  # type: ignore[method-assign]
    model.learn(rollout, reset_num_timesteps=False)  # group 1's joint update: only its steps train the sub-policies
    assert not th.equal(_flat(model.policy.subpolicy_parameters()), sub0)
    assert seen and all((g == 1).all() for g in seen) and sum(len(g) for g in seen) * 2 == rollout * model.n_epochs


def test_task_group_weights():
    from sb3_primitives.mlsh.groups import group_mean_weights, group_offsets, subpolicy_group_weights

    chosen, groups = th.tensor([0, 0, 1, 0, 1, 1]), th.tensor([0, 0, 0, 1, 1, 1])
    weights = subpolicy_group_weights(chosen, groups, 2, 2)
    # sub-policy 0: group 0's mean (2 samples) and group 1's (1) averaged; sub-policy 1: group 0 (1), group 1 (2)
    assert weights.tolist() == [0.25, 0.25, 0.5, 0.5, 0.25, 0.25]
    assert group_mean_weights(groups[2:], 2).tolist() == pytest.approx([1.0, 1 / 3, 1 / 3, 1 / 3])
    assert group_offsets(4, 3, 3).tolist() == [0, 1, 3, 4]


def test_task_groups_save_load(tmp_path):
    model = _group_model()
    model.learn_tasks(1)
    obs = model.env.reset()
    path = tmp_path / "mlsh_groups.zip"
    model.save(path)
    loaded = MLSHPPO.load(path, env=_bandits(n_envs=4))
    assert loaded.n_task_groups == 2 and loaded.policy.n_masters == 2
    assert loaded.group_iterations.tolist() == model.group_iterations.tolist() and loaded.group_tasks == model.group_tasks
    for a, b in zip(model.policy.state_dict().values(), loaded.policy.state_dict().values(), strict=True):
        assert th.equal(a, b)
    for group in (0, 1, np.array([0, 1, 1, 0])):
        np.testing.assert_array_equal(
            model.predict(obs, deterministic=True, task_group=group)[0],
            loaded.predict(obs, deterministic=True, task_group=group)[0],
        )
    logits, _ = loaded.policy.master_forward(obs_tensor := th.as_tensor(obs), th.tensor([1, 0, 1, 0]))
    assert th.allclose(logits[0], loaded.policy._one_master(obs_tensor, 1)[0][0])
    loaded.learn_tasks(1, reset_num_timesteps=False)  # both optimizers (G master parameter groups) restored
    single = MLSHPPO.load(path)  # no env: predict uses group 0's master
    expected = model.predict(obs[:1], deterministic=True)[0]
    np.testing.assert_array_equal(single.predict(obs[:1], deterministic=True)[0], expected)
