"""Plug-and-play primitives (sb3_primitives.tools.transfer): combine, add, remove, freeze, transfer with observation growth."""

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3 as sb3
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_primitives import A2C, PPO, InfoBottleneckEnsemblePolicy
from sb3_primitives.tools.transfer import (
    SliceFreezingOptimizer,
    add_primitives,
    combine,
    freeze_primitives,
    frozen_primitives,
    remove_primitives,
    transfer_to_env,
    unfreeze_primitives,
)


class AppendGoal(gym.ObservationWrapper):
    """Observation ``[x, g]``: a constant 2-D "goal" appended to the wrapped env's 1-D Box observation."""

    def __init__(self, env: gym.Env, goal: tuple[float, float] = (0.7, -1.3)) -> None:
        super().__init__(env)
        low, high = env.observation_space.low, env.observation_space.high
        self.goal = np.asarray(goal, dtype=np.float32)
        self.observation_space = spaces.Box(
            np.concatenate([low, [-5.0, -5.0]]).astype(np.float32), np.concatenate([high, [5.0, 5.0]]).astype(np.float32)
        )

    def observation(self, observation: np.ndarray) -> np.ndarray:
        return np.concatenate([observation, self.goal]).astype(np.float32)


class SmallMlpExtractor(BaseFeaturesExtractor):
    """An extractor with parameters (so the stacked extractor slices and its input layer are exercised)."""

    def __init__(self, observation_space: spaces.Box, features_dim: int = 8) -> None:
        super().__init__(observation_space, features_dim)
        self.net = nn.Sequential(nn.Linear(int(np.prod(observation_space.shape)), features_dim), nn.Tanh())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.net(observations)


def small_kwargs(**kwargs):
    return dict(dict(n_primitives=2, net_arch=[16], latent_dim=4), **kwargs)


def make_ppo(env="CartPole-v1", seed=0, **policy_kwargs):
    return PPO("MlpPolicy", env, n_steps=32, batch_size=16, n_epochs=2, seed=seed, policy_kwargs=small_kwargs(**policy_kwargs))


def random_obs(space: spaces.Box, n: int = 16, seed: int = 0) -> th.Tensor:
    rng = np.random.default_rng(seed)
    return th.as_tensor(rng.normal(size=(n, *space.shape)), dtype=th.float32)


def random_actions(space: spaces.Space, n: int = 16) -> th.Tensor:
    space.seed(1)
    return th.as_tensor(np.stack([space.sample() for _ in range(n)]))


def assert_same_behaviour(policy_a, policy_b, obs_a, obs_b=None, values=True) -> None:
    """Same log-probs (all actions), entropy, deterministic actions and (optionally) values."""
    obs_b = obs_a if obs_b is None else obs_b
    with th.no_grad():
        dist_a, dist_b = policy_a.get_distribution(obs_a), policy_b.get_distribution(obs_b)
        actions = random_actions(policy_a.action_space, obs_a.shape[0])
        th.testing.assert_close(dist_a.log_prob(actions), dist_b.log_prob(actions), atol=1e-5, rtol=1e-5)
        th.testing.assert_close(dist_a.entropy(), dist_b.entropy(), atol=1e-5, rtol=1e-5)
        th.testing.assert_close(policy_a._predict(obs_a, deterministic=True), policy_b._predict(obs_b, deterministic=True))
        if values:
            th.testing.assert_close(policy_a.predict_values(obs_a), policy_b.predict_values(obs_b), atol=1e-5, rtol=1e-5)


def perturb(policy, seed: int = 0) -> None:
    """Move every parameter away from its initialisation (a trained-looking, asymmetric model)."""
    gen = th.Generator().manual_seed(seed)
    with th.no_grad():
        for param in policy.parameters():
            param.add_(0.3 * th.randn(param.shape, generator=gen))


# --- combine ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "env_id,policy_kwargs",
    [
        ("CartPole-v1", {}),
        ("CartPole-v1", dict(selection="argmax", share_features_extractor=False)),
        ("CartPole-v1", dict(gating="learned", selection="sample")),
        ("CartPole-v1", dict(features_extractor_class=SmallMlpExtractor, share_features_extractor=False)),
        ("CartPole-v1", dict(share_primitive_trunk=True, features_extractor_class=SmallMlpExtractor)),
        ("Pendulum-v1", dict(decoder_net_arch=[8])),
    ],
)
def test_combine_with_copy_of_itself_preserves_distribution_and_value(env_id, policy_kwargs):
    model = make_ppo(env_id, **policy_kwargs)
    perturb(model.policy)
    combined = combine(model, model)
    assert isinstance(combined, PPO) and combined is not model
    assert combined.policy.n_primitives == 4
    assert combined.rollout_buffer.n_primitives == 4
    obs = random_obs(model.observation_space)
    assert_same_behaviour(model.policy, combined.policy, obs)
    # alpha halves per copy, value heads are halved so that V = sum_k V_k is preserved
    with th.no_grad():
        _, alpha = model.policy.primitive_weights(obs)
        _, alpha2 = combined.policy.primitive_weights(obs)
        th.testing.assert_close(alpha2, th.cat([alpha, alpha], dim=1) / 2, atol=1e-6, rtol=1e-5)
        v, v2 = model.policy.predict_primitive_values(obs), combined.policy.predict_primitive_values(obs)
        th.testing.assert_close(v2, th.cat([v, v], dim=1) / 2, atol=1e-6, rtol=1e-5)


def test_combine_two_models_orders_primitives_and_averages_values():
    model_a, model_b = make_ppo(seed=0), make_ppo(seed=1)
    perturb(model_a.policy, 0)
    perturb(model_b.policy, 1)
    combined = combine(model_a, model_b)
    obs = random_obs(model_a.observation_space)
    with th.no_grad():
        out_a, out_b = model_a.policy.primitive_forward(obs), model_b.policy.primitive_forward(obs)
        out = combined.policy.primitive_forward(obs)
        th.testing.assert_close(out.info_costs, th.cat([out_a.info_costs, out_b.info_costs], dim=1))
        th.testing.assert_close(out.action_params, th.cat([out_a.action_params, out_b.action_params], dim=1))
        th.testing.assert_close(out.values, th.cat([out_a.values, out_b.values], dim=1) / 2)
        v = combined.policy.predict_values(obs)
        th.testing.assert_close(v, (model_a.policy.predict_values(obs) + model_b.policy.predict_values(obs)) / 2)
    unscaled = combine(model_a, model_b, scale_values=False)
    with th.no_grad():
        th.testing.assert_close(unscaled.policy.primitive_forward(obs).values, th.cat([out_a.values, out_b.values], dim=1))


def test_combine_policies_returns_a_policy():
    policy_a, policy_b = make_ppo(seed=0).policy, make_ppo(seed=1).policy
    combined = combine([policy_a, policy_b])
    assert isinstance(combined, InfoBottleneckEnsemblePolicy) and combined.n_primitives == 4
    assert all(p.shape[0] == 4 for name, p in combined.named_parameters() if name.startswith("pi_net"))
    n_params = sum(p.numel() for p in combined.parameters())
    assert sum(p.numel() for group in combined.optimizer.param_groups for p in group["params"]) == n_params


def test_combined_model_trains_saves_and_loads(tmp_path):
    model = A2C("MlpPolicy", "CartPole-v1", n_steps=8, seed=0, balance_coef=1.0, balance_horizon=4,
                policy_kwargs=small_kwargs())  # fmt: skip
    model.learn(64)
    assert model.balance_usage is not None and len(model.balance_usage) == 2  # the balance's running usage
    combined = combine(model, model)
    assert combined.balance_usage is None  # of 2 other primitives: it starts again uniform over the 4
    combined.learn(64)
    assert combined.rollout_buffer.alphas.shape[-1] == 4 and len(combined.balance_usage) == 4
    combined.save(tmp_path / "combined.zip")
    loaded = A2C.load(tmp_path / "combined.zip", env=gym.make("CartPole-v1"))
    assert loaded.policy.n_primitives == 4
    obs = random_obs(model.observation_space)
    assert_same_behaviour(combined.policy, loaded.policy, obs)
    loaded.learn(32)


# --- add / remove ---------------------------------------------------------------------------------------------------
def test_add_copies_preserves_behaviour_and_fresh_primitives_are_new():
    model = make_ppo()
    perturb(model.policy)
    copied = add_primitives(model, copies=[0, 1])  # the paper's copy step: 2 -> 4
    assert copied.policy.n_primitives == 4
    obs = random_obs(model.observation_space)
    assert_same_behaviour(model.policy, copied.policy, obs)
    grown = add_primitives(model, n_fresh=1, copies=[1])
    assert grown.policy.n_primitives == 4
    with th.no_grad():
        old, new = model.policy.primitive_forward(obs), grown.policy.primitive_forward(obs)
        th.testing.assert_close(new.info_costs[:, :2], old.info_costs)
        th.testing.assert_close(new.info_costs[:, 2], old.info_costs[:, 1])
        th.testing.assert_close(new.values[:, 1], old.values[:, 1] / 2)  # primitive 1 and its copy share its head
        th.testing.assert_close(new.values[:, 0], old.values[:, 0])
    fresh_weight = grown.policy.ensemble.trunk[0].weight[3]  # policy trunk of the fresh primitive
    assert not any(th.equal(fresh_weight, w) for w in model.policy.ensemble.trunk[0].weight)
    grown.learn(32)


def test_remove_primitives_renormalises_alpha():
    model = make_ppo(n_primitives=3)
    perturb(model.policy)
    reduced = remove_primitives(model, [1])
    assert reduced.policy.n_primitives == 2 and reduced.rollout_buffer.n_primitives == 2
    obs = random_obs(model.observation_space)
    with th.no_grad():
        costs, alpha = model.policy.primitive_weights(obs)
        costs2, alpha2 = reduced.policy.primitive_weights(obs)
        kept = alpha[:, [0, 2]]
        th.testing.assert_close(costs2, costs[:, [0, 2]])
        th.testing.assert_close(alpha2, kept / kept.sum(1, keepdim=True), atol=1e-6, rtol=1e-5)
        th.testing.assert_close(alpha2.sum(1), th.ones(obs.shape[0]))
        values = model.policy.predict_primitive_values(obs)
        th.testing.assert_close(reduced.policy.predict_primitive_values(obs), values[:, [0, 2]])
    reduced.learn(32)


def test_remove_primitives_learned_gate_selects_columns():
    model = make_ppo(n_primitives=3, gating="learned")
    perturb(model.policy)
    reduced = remove_primitives(model, 0)
    obs = random_obs(model.observation_space)
    with th.no_grad():
        _, alpha = model.policy.primitive_weights(obs)
        _, alpha2 = reduced.policy.primitive_weights(obs)
    th.testing.assert_close(alpha2, alpha[:, 1:] / alpha[:, 1:].sum(1, keepdim=True), atol=1e-6, rtol=1e-5)


# --- growing the observation ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "policy_kwargs",
    [{}, dict(net_arch=[]), dict(features_extractor_class=SmallMlpExtractor, share_features_extractor=False)],
)
def test_transfer_grows_observation_with_identical_actions(policy_kwargs, tmp_path):
    model = make_ppo("Pendulum-v1", **policy_kwargs)
    perturb(model.policy)
    grown = transfer_to_env(model, AppendGoal(gym.make("Pendulum-v1")), primitives=[0, 0, 1, 1])
    assert grown.observation_space.shape == (5,) and grown.policy.n_primitives == 4
    obs = random_obs(model.observation_space)
    goal = th.randn(obs.shape[0], 2)
    assert_same_behaviour(model.policy, grown.policy, obs, th.cat([obs, goal], dim=1))
    grown.save(tmp_path / "grown.zip")
    loaded = PPO.load(tmp_path / "grown.zip", env=AppendGoal(gym.make("Pendulum-v1")))
    assert_same_behaviour(model.policy, loaded.policy, obs, th.cat([obs, goal], dim=1))
    # the layers that see the observation got zero weights for g; training moves them (it can learn to use g)
    old_state, state = model.policy.state_dict(), grown.policy.state_dict()
    grown_keys = [key for key in state if key.endswith("weight") and state[key].shape[1:] != old_state[key].shape[1:]]
    assert grown_keys
    new_part = {key: state[key].narrow(-1 if "extractor" in key else 1, 3, 2).clone() for key in grown_keys}
    assert all(th.count_nonzero(part) == 0 for part in new_part.values())
    grown.learn(64)
    state = grown.policy.state_dict()
    assert all(th.count_nonzero(state[key].narrow(-1 if "extractor" in key else 1, 3, 2)) > 0 for key in grown_keys)


def test_transfer_flat_sb3_model_grows_observation():
    flat = sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=16, seed=0, policy_kwargs=dict(net_arch=[16]))
    perturb(flat.policy)
    grown = transfer_to_env(flat, AppendGoal(gym.make("CartPole-v1")))
    assert isinstance(grown, sb3.PPO)
    obs = random_obs(flat.observation_space)
    obs2 = th.cat([obs, th.randn(obs.shape[0], 2)], dim=1)
    with th.no_grad():
        th.testing.assert_close(
            flat.policy.get_distribution(obs).distribution.logits, grown.policy.get_distribution(obs2).distribution.logits
        )
        th.testing.assert_close(flat.policy.predict_values(obs), grown.policy.predict_values(obs2))
    grown.learn(32)


def test_transfer_to_same_layout_keeps_counters_and_trains():
    model = make_ppo()
    model.learn(64)
    moved = transfer_to_env(model, gym.make("CartPole-v1"))
    assert moved.num_timesteps == model.num_timesteps
    assert_same_behaviour(model.policy, moved.policy, random_obs(model.observation_space))
    moved.learn(32, reset_num_timesteps=False)
    assert moved.num_timesteps > model.num_timesteps


def test_transfer_policy_to_observation_space():
    policy = make_ppo("Pendulum-v1").policy
    grown_space = AppendGoal(gym.make("Pendulum-v1")).observation_space
    grown = transfer_to_env(policy, grown_space)
    assert isinstance(grown, InfoBottleneckEnsemblePolicy) and grown.observation_space == grown_space
    obs = random_obs(policy.observation_space)
    assert_same_behaviour(policy, grown, obs, th.cat([obs, th.ones(obs.shape[0], 2)], dim=1))


# --- freezing -------------------------------------------------------------------------------------------------------
def primitive_slices(policy, indices):
    """Every slice of the primitives ``indices``, by the axes the ensemble declares (the learned gate is no one's)."""
    axes, k = policy.primitive_axes(), policy.n_primitives
    slices = {}
    for name, param in policy.named_parameters():
        axis = axes[name]
        if axis is not None and axis.role != "gate":
            slices[name] = param.detach().unflatten(axis.dim, (axis.groups, k)).movedim(axis.dim + 1, 0)[indices].clone()
    assert slices
    return slices


@pytest.mark.parametrize("algo", [PPO, A2C])
def test_frozen_primitives_do_not_move_during_learn(algo, tmp_path):
    kwargs = dict(n_steps=32, batch_size=16, n_epochs=3) if algo is PPO else dict(n_steps=8)
    policy_kwargs = small_kwargs(n_primitives=3, features_extractor_class=SmallMlpExtractor, share_features_extractor=False)
    model = algo("MlpPolicy", "Pendulum-v1", seed=0, policy_kwargs=policy_kwargs, **kwargs)
    model.learn(64)  # momentum / RMSprop statistics exist before freezing
    freeze_primitives(model, [0, 2])
    assert frozen_primitives(model) == [0, 2]
    assert isinstance(model.policy.optimizer, SliceFreezingOptimizer)
    # the extractor has 2K instances (policy trunks, then value trunks): freeze both halves
    frozen_before = primitive_slices(model.policy, [0, 2])
    extractor_before = model.policy.features_extractor.stacked_params["net__0__weight"].detach().clone()
    free_before = primitive_slices(model.policy, [1])
    model.learn(128)
    for name, value in primitive_slices(model.policy, [0, 2]).items():
        assert th.equal(value, frozen_before[name]), name
    extractor = model.policy.features_extractor.stacked_params["net__0__weight"].detach()
    assert th.equal(extractor[[0, 2, 3, 5]], extractor_before[[0, 2, 3, 5]])
    assert not th.equal(extractor[[1, 4]], extractor_before[[1, 4]])
    assert any(not th.equal(v, free_before[n]) for n, v in primitive_slices(model.policy, [1]).items())

    # persists through save / load with SB3's own load
    model.save(tmp_path / "frozen.zip")
    loaded = algo.load(tmp_path / "frozen.zip", env=gym.make("Pendulum-v1"))
    assert frozen_primitives(loaded) == [0, 2]
    before = primitive_slices(loaded.policy, [0, 2])
    loaded.learn(64)
    for name, value in primitive_slices(loaded.policy, [0, 2]).items():
        assert th.equal(value, before[name]), name

    # unfreeze: they train again
    unfreeze_primitives(loaded, [0])
    assert frozen_primitives(loaded) == [2]
    before = primitive_slices(loaded.policy, [0])
    loaded.learn(64)
    assert any(not th.equal(v, before[n]) for n, v in primitive_slices(loaded.policy, [0]).items())
    unfreeze_primitives(loaded)
    assert frozen_primitives(loaded) == [] and not isinstance(loaded.policy.optimizer, SliceFreezingOptimizer)


def test_frozen_slices_have_zero_gradients_and_survive_momentum():
    policy = make_ppo(n_primitives=2).policy
    weight = policy.ensemble.trunk[0].weight  # rows [0, K): policy trunks

    def backward() -> None:
        policy.optimizer.zero_grad()
        out = policy.primitive_forward(random_obs(policy.observation_space))
        (out.action_params.sum() + out.values.sum()).backward()

    for _ in range(3):  # Adam moments for every slice
        backward()
        policy.optimizer.step()
    freeze_primitives(policy, 1)
    saved = weight.detach().clone()
    backward()
    assert th.count_nonzero(weight.grad[1]) == 0 and th.count_nonzero(weight.grad[0]) > 0
    policy.optimizer.step()
    assert th.equal(weight.detach()[1], saved[1]) and not th.equal(weight.detach()[0], saved[0])
    # zero gradients: momentum alone still moves the free slice, never the frozen one
    saved = weight.detach().clone()
    policy.optimizer.zero_grad(set_to_none=False)
    policy.optimizer.step()
    assert th.equal(weight.detach()[1], saved[1]) and not th.equal(weight.detach()[0], saved[0])


def test_frozen_policy_save_load(tmp_path):
    policy = make_ppo().policy
    freeze_primitives(policy, [1])
    policy.save(tmp_path / "policy.pt")
    loaded = InfoBottleneckEnsemblePolicy.load(tmp_path / "policy.pt")
    assert frozen_primitives(loaded) == [1]


def test_frozen_state_follows_primitives_through_rebuilds():
    model = make_ppo(n_primitives=3)
    freeze_primitives(model, [2])
    assert frozen_primitives(remove_primitives(model, [0])) == [1]
    assert frozen_primitives(add_primitives(model, copies=[2], n_fresh=1)) == [2, 3]
    assert frozen_primitives(combine(model, make_ppo(n_primitives=3, seed=1))) == [2]


# --- errors ---------------------------------------------------------------------------------------------------------
def test_combine_different_action_spaces_raises():
    with pytest.raises(ValueError, match="action space"):
        combine(make_ppo("CartPole-v1"), make_ppo("Acrobot-v1"))
    with pytest.raises(ValueError, match="observation space"):
        combine(make_ppo("Pendulum-v1"), PPO("MlpPolicy", AppendGoal(gym.make("Pendulum-v1")), policy_kwargs=small_kwargs()))
    with pytest.raises(ValueError, match="architecture"):
        combine(make_ppo(), make_ppo(latent_dim=8))
    with pytest.raises(TypeError, match="InfoBottleneckEnsemblePolicy"):
        combine(make_ppo(), sb3.PPO("MlpPolicy", "CartPole-v1"))
    with pytest.raises(ValueError, match="at least one"):
        combine()
    # one trunk (or one learned gate) for all primitives: two different models cannot be merged
    for shared in (dict(share_primitive_trunk=True, features_extractor_class=SmallMlpExtractor), dict(gating="learned")):
        with pytest.raises(ValueError, match="shared by all primitives"):
            combine(make_ppo(seed=0, **shared), make_ppo(seed=1, **shared))


def test_grow_to_smaller_observation_raises():
    model = PPO("MlpPolicy", AppendGoal(gym.make("Pendulum-v1")), policy_kwargs=small_kwargs())
    with pytest.raises(ValueError, match="smaller"):
        transfer_to_env(model, gym.make("Pendulum-v1"))
    # a 2-D Box cannot grow
    image_env = gym.make("CartPole-v1")
    image_env.observation_space = spaces.Box(0, 1, (2, 3), np.float32)
    with pytest.raises(ValueError, match="1-D Box"):
        transfer_to_env(make_ppo(), image_env.observation_space)


def test_remove_every_primitive_and_out_of_range_raise():
    model = make_ppo(n_primitives=2)
    with pytest.raises(ValueError, match="every primitive"):
        remove_primitives(model, [0, 1])
    with pytest.raises(ValueError, match="out of range"):
        remove_primitives(model, [2])
    with pytest.raises(ValueError, match="out of range"):
        freeze_primitives(model, [-1])
    with pytest.raises(ValueError, match="out of range"):
        add_primitives(model, copies=[5])
    with pytest.raises(ValueError, match="out of range"):
        transfer_to_env(model, gym.make("CartPole-v1"), primitives=[0, 3])
    with pytest.raises(ValueError, match="repeat"):
        remove_primitives(model, [0, 0])
    with pytest.raises(ValueError, match="n_fresh"):
        add_primitives(model)
    with pytest.raises(TypeError, match="integers"):
        freeze_primitives(model, ["0"])
    with pytest.raises(TypeError, match="InfoBottleneckEnsemblePolicy"):
        freeze_primitives(sb3.PPO("MlpPolicy", "CartPole-v1"), [0])


# --- action spaces (issue 15, case 4) ---------------------------------------------------------------------------------
class ActionSpaceEnv(gym.Env):
    """CartPole's observation space with any action space (for transfer checks)."""

    def __init__(self, action_space: spaces.Space):
        self.observation_space = gym.make("CartPole-v1").observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample() * 0, {}

    def step(self, action):
        return self.observation_space.sample() * 0, 1.0, False, False, {}


@pytest.mark.parametrize(
    "old, new, difference",
    [
        (spaces.Discrete(2), spaces.Discrete(3), "n = 2 vs 3"),
        (spaces.MultiDiscrete([2, 3]), spaces.MultiDiscrete([3, 2]), "nvec"),
        (spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (3,)), "shape"),
        (spaces.Discrete(2), spaces.Box(-1, 1, (2,)), "Discrete vs Box"),
    ],
)
def test_transfer_refuses_another_action_space(old, new, difference):
    model = make_ppo(ActionSpaceEnv(old))
    with pytest.raises(ValueError, match=difference) as error:
        transfer_to_env(model, ActionSpaceEnv(new))
    assert "reset_decoder=True" in str(error.value)
    with pytest.raises(ValueError, match="reset_decoder"):
        combine(model, model, env=ActionSpaceEnv(new))


def test_transfer_with_reset_decoder_keeps_encoders():
    model = make_ppo(ActionSpaceEnv(spaces.Discrete(2)))
    perturb(model.policy)
    moved = transfer_to_env(model, ActionSpaceEnv(spaces.Box(-1, 1, (3,))), reset_decoder=True)
    assert isinstance(moved.action_space, spaces.Box) and moved.policy.n_primitives == model.policy.n_primitives
    obs = random_obs(model.observation_space)
    with th.no_grad():
        old, new = model.policy.primitive_forward(obs), moved.policy.primitive_forward(obs)
    th.testing.assert_close(new.info_costs, old.info_costs)  # encoders, trunks and values carried over
    th.testing.assert_close(new.values, old.values)
    assert new.action_params.shape[-1] == 3
    old_state, new_state = model.policy.state_dict(), moved.policy.state_dict()
    assert not any(key.startswith("ensemble.action_net") and th.equal(new_state[key], old_state[key]) for key in old_state)
    moved.learn(32)


def test_primitive_indices_accept_numpy_and_single_ints():
    model = make_ppo(n_primitives=3)
    freeze_primitives(model, np.array([0, 2]))
    assert frozen_primitives(model) == [0, 2]
    assert add_primitives(model, copies=1).policy.n_primitives == 4
    assert add_primitives(model, copies=np.int64(2)).policy.n_primitives == 4
    with pytest.raises(ValueError, match="copies"):
        add_primitives(model, copies=[True])


def test_every_parameter_has_a_declared_primitive_axis():
    """transfer and freezing read the declaration; a parameter or buffer without one is an error, not 'shared'."""
    for policy_kwargs in (
        {},
        dict(net_arch=dict(pi=[8], vf=[4]), gating="learned", share_features_extractor=False),
        dict(features_extractor_class=SmallMlpExtractor, share_primitive_trunk=True, decoder_net_arch=[4]),
    ):
        for env in ("CartPole-v1", "Pendulum-v1"):
            policy = make_ppo(env, **policy_kwargs).policy
            axes = policy.primitive_axes()
            assert set(axes) == set(policy.state_dict())
            for key, axis in axes.items():
                if axis is not None:
                    assert policy.state_dict()[key].shape[axis.dim] == axis.groups * policy.n_primitives, key
    policy = make_ppo().policy
    policy.ensemble.extra = nn.Linear(2, 2)  # a module added without a declaration
    with pytest.raises(RuntimeError, match="no declared primitive axis"):
        policy.primitive_axes()
