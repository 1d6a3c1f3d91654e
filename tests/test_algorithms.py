"""PrimitivesPPO / PrimitivesA2C: rollouts, GAE, save / load, prediction, determinism."""

import subprocess
import sys
from functools import partial

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvBox, IdentityEnvMultiBinary, IdentityEnvMultiDiscrete

from sb3_primitives import A2C, PPO, InfoBottleneckEnsemblePolicy, PrimitivesRolloutBuffer
from sb3_primitives.common.distributions import SELECTION_MODES
from sb3_primitives.common.losses import primitive_losses, selection_trust_loss

ALGOS = {"ppo": (PPO, dict(n_steps=32, batch_size=32, n_epochs=2)), "a2c": (A2C, dict(n_steps=8))}


def test_gae():
    """sum_k A_k equals SB3's own GAE on the total reward with V = sum_k V_k."""
    rng = np.random.default_rng(0)
    n_steps, n_envs, k = 17, 3, 4
    obs_space, act_space = spaces.Box(-1, 1, (2,)), spaces.Discrete(2)
    ours = PrimitivesRolloutBuffer(n_steps, obs_space, act_space, gamma=0.97, gae_lambda=0.9, n_envs=n_envs, n_primitives=k)
    sb3 = RolloutBuffer(n_steps, obs_space, act_space, gamma=0.97, gae_lambda=0.9, n_envs=n_envs)
    for _ in range(n_steps):
        alpha = rng.dirichlet(np.ones(k), size=n_envs).astype(np.float32)
        reward = rng.normal(size=n_envs).astype(np.float32)
        values_k = th.as_tensor(rng.normal(size=(n_envs, k)).astype(np.float32))
        starts = rng.random(n_envs) < 0.2
        common = (rng.normal(size=(n_envs, 2)), rng.integers(0, 2, size=(n_envs, 1)), reward, starts)
        ours.add_primitive_fields(
            th.zeros(n_envs, k, 1), th.as_tensor(alpha), th.zeros(n_envs, dtype=th.long), values_k,
            alpha * reward[:, None], reward, th.zeros(n_envs, k),
        )  # fmt: skip
        ours.add(*common, values_k.sum(-1), th.zeros(n_envs))
        sb3.add(*common, values_k.sum(-1), th.zeros(n_envs))
    last_values = th.as_tensor(rng.normal(size=(n_envs, k)).astype(np.float32))
    dones = np.array([True, False, False])
    ours.compute_returns_and_advantage(last_values, dones)
    sb3.compute_returns_and_advantage(last_values.sum(-1), dones)
    np.testing.assert_allclose(ours.advantages_k.sum(-1), sb3.advantages, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ours.returns, sb3.returns, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(ours.returns_k.sum(-1), sb3.returns, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_gae_with_timeouts(algo: str):
    """In a real rollout with truncations the split rewards sum back to the environment reward plus each
    primitive's own timeout bootstrap gamma V_k(s_T), and SB3's total reward field agrees."""
    cls, kwargs = ALGOS[algo]
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0, env_kwargs=dict(max_episode_steps=7))
    model = cls("MlpPolicy", env, seed=0, policy_kwargs=dict(n_primitives=3), **{**kwargs, "n_steps": 32})
    model.learn(64)
    buffer = model.rollout_buffer  # flattened by train(): (n_steps * n_envs, ...)
    total_rewards = buffer.swap_and_flatten(buffer.rewards).reshape(-1)  # SB3 does not flatten its reward field
    np.testing.assert_allclose(buffer.rewards_k.sum(-1), total_rewards, rtol=1e-5, atol=1e-5)
    env_rewards = buffer.env_rewards.reshape(-1)
    bootstrap = buffer.rewards_k.sum(-1) - env_rewards
    truncated = np.abs(bootstrap) > 1e-6
    assert truncated.any(), "the rollout must contain timeouts"
    # without a timeout the split is exact: r_k = alpha_k r
    np.testing.assert_allclose(
        buffer.rewards_k[~truncated], buffer.alphas[~truncated] * env_rewards[~truncated, None], rtol=1e-5, atol=1e-6
    )
    # every truncated step bootstraps with gamma V_k(s_T) (CartPole's rewards are 1, so sum_k alpha_k r = 1)
    assert np.all(np.abs(buffer.rewards_k[truncated].sum(-1) - 1.0 - bootstrap[truncated]) < 1e-5)


def _train(algo: str, env_id="CartPole-v1", seed: int = 0, steps: int = 64, **policy_kwargs):
    cls, kwargs = ALGOS[algo]
    model = cls("MlpPolicy", env_id, seed=seed, policy_kwargs=dict(n_primitives=3, **policy_kwargs), **kwargs)
    return model.learn(steps)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_deterministic(algo: str):
    """Same seed, same parameters."""
    first, second = _train(algo, seed=3), _train(algo, seed=3)
    for (name, p1), (_, p2) in zip(first.policy.state_dict().items(), second.policy.state_dict().items()):
        th.testing.assert_close(p1, p2, rtol=0, atol=0, msg=name)
    third = _train(algo, seed=4)
    assert any(not th.equal(p1, p3) for p1, p3 in zip(first.policy.parameters(), third.policy.parameters()))


@pytest.mark.parametrize("selection", SELECTION_MODES)
@pytest.mark.parametrize(
    "make_env",
    [lambda: gym.make("CartPole-v1"), lambda: IdentityEnvBox(eps=0.5), IdentityEnvMultiDiscrete, IdentityEnvMultiBinary],
)
def test_predict(selection: str, make_env):
    env = make_env()
    model = PPO("MlpPolicy", env, n_steps=16, batch_size=16, seed=0, policy_kwargs=dict(n_primitives=3, selection=selection))
    obs, _ = env.reset(seed=0)
    action, state = model.predict(obs, deterministic=True)
    assert state is None and env.action_space.contains(action)
    for _ in range(3):
        assert np.array_equal(model.predict(obs, deterministic=True)[0], action)
    batch = np.stack([env.observation_space.sample() for _ in range(5)])
    actions, _ = model.predict(batch, deterministic=False)
    assert actions.shape == (5, *env.action_space.shape)
    # deterministic = z = mu, the most informed primitive's mode
    obs_t = model.policy.obs_to_tensor(obs)[0]
    with th.no_grad():
        outputs = model.policy.primitive_forward(obs_t, None)
        k = outputs.log_alpha.argmax(-1)
        mode = model.policy.distribution_from_outputs(outputs).primitive_actions(deterministic=True)[0, k[0]]
    np.testing.assert_allclose(np.asarray(mode.numpy(), dtype=np.float64).reshape(action.shape), action, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("algo", list(ALGOS))
def test_save_load(tmp_path, algo: str):
    cls = ALGOS[algo][0]
    model = _train(algo, selection="sample", latent_dim=5, temperature=0.7, gating="learned")
    model.beta_ind = 0.009
    obs = np.stack([model.observation_space.sample() for _ in range(10)])
    before, _ = model.predict(obs, deterministic=True)
    values_before = model.policy.predict_values(model.policy.obs_to_tensor(obs)[0]).detach()
    model.save(tmp_path / "model.zip")
    loaded = cls.load(tmp_path / "model.zip", env=make_vec_env("CartPole-v1", n_envs=1))
    assert isinstance(loaded, cls) and loaded.beta_ind == 0.009
    assert loaded.policy.n_primitives == 3 and loaded.policy.latent_dim == 5 and loaded.policy.selection == "sample"
    assert loaded.policy.gating == "learned" and loaded.policy.temperature == 0.7
    assert loaded.policy.share_features_extractor == model.policy.share_features_extractor
    for (name, p1), (_, p2) in zip(model.policy.state_dict().items(), loaded.policy.state_dict().items()):
        th.testing.assert_close(p1, p2, msg=name)
    after, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before, after)
    th.testing.assert_close(loaded.policy.predict_values(loaded.policy.obs_to_tensor(obs)[0]).detach(), values_before)
    # continued training after load, and set_env
    loaded.set_env(make_vec_env("CartPole-v1", n_envs=1, seed=1))
    loaded.learn(64, reset_num_timesteps=False)
    assert loaded.num_timesteps >= 128
    # a fresh process sees the same deterministic actions
    np.save(tmp_path / "obs.npy", obs)
    code = (
        f"import numpy as np; from sb3_primitives import {cls.__name__} as C; "
        f"m = C.load(r'{tmp_path / 'model.zip'}'); "
        f"print(m.predict(np.load(r'{tmp_path / 'obs.npy'}'), deterministic=True)[0].tolist())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert eval(out.strip().splitlines()[-1]) == before.tolist()
    # policy.save / load
    model.policy.save(tmp_path / "policy.pth")
    policy = InfoBottleneckEnsemblePolicy.load(tmp_path / "policy.pth")
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], before)


def test_logs_primitive_statistics():
    model = _train("ppo", steps=32)
    values = model.logger.name_to_value
    usage = [values[f"primitives/usage_{k}"] for k in range(3)]
    alpha = [values[f"primitives/alpha_{k}"] for k in range(3)]
    assert abs(sum(usage) - 1) < 1e-6 and abs(sum(alpha) - 1) < 1e-5
    keys = ["primitives/alpha_entropy", "primitives/info_cost_0", "train/l_reg", "train/info_ind_loss"]
    keys += ["train/reward_share_cov", "train/policy_gradient_loss", "train/value_loss", "train/entropy_loss"]  # PPO
    for key in keys:
        assert key in values and np.isfinite(values[key]), key
    assert 0 <= values["primitives/alpha_entropy"] <= np.log(3) + 1e-6


def test_a2c_logs_sb3_a2c_keys():
    """A2C logs what SB3's A2C logs (no PPO-only approx_kl / clip_fraction) plus the primitives' own keys."""
    import stable_baselines3 as sb3

    ours = _train("a2c", steps=64).logger.name_to_value
    stock = sb3.A2C("MlpPolicy", "CartPole-v1", n_steps=8, seed=0).learn(64).logger.name_to_value
    train_keys = {key for key in ours if key.startswith("train/")}
    stock_keys = {key for key in stock if key.startswith("train/")}
    assert stock_keys <= train_keys
    assert "train/approx_kl" not in train_keys and "train/clip_fraction" not in train_keys


def test_reward_share_covariance():
    """The logged reward-share figure is 0 when the reward does not depend on the selection, positive otherwise."""
    from sb3_primitives.common.losses import reward_share_covariance

    rewards = th.tensor([1.0, 0.0, 1.0, 0.0])
    uniform = th.full((4, 2), 0.5)
    assert reward_share_covariance(uniform, rewards).item() == 0.0
    aligned = th.tensor([[0.9, 0.1], [0.1, 0.9], [0.9, 0.1], [0.1, 0.9]])  # primitive 0 selected where r = 1
    assert reward_share_covariance(aligned, rewards).item() == pytest.approx(0.4)


def test_samples_are_flat():
    """Per-sample fields are 1-D: a (B, 1) tensor broadcasts silently to (B, B) against (B,)."""
    model = _train("ppo", steps=32)
    batch = next(model.rollout_buffer.get(8))
    assert batch.chosen.shape == (8,) and batch.env_rewards.shape == (8,) and batch.old_log_prob.shape == (8,)
    assert batch.noise.shape == (8, 3, model.policy.latent_dim) and batch.advantages_k.shape == (8, 3)


def test_information_terms_lower_costs():
    """beta_ind > 0 with no reward signal lowers the information costs (on CartPole the centered reward share is 0)."""
    env = IdentityEnvBox(eps=0.5, ep_length=20)
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=20, learning_rate=3e-3, vf_coef=0.0, seed=0,
                beta_ind=1.0, beta_reg=1.0, ent_coef=0.0,
                policy_kwargs=dict(n_primitives=2, latent_dim=4, encoder_log_std_init=0.0))  # fmt: skip  # sigma <= 1: floor 0
    with th.no_grad():
        model.policy.ensemble.encoder.weight[..., : model.policy.latent_dim].mul_(300)  # start with large costs (mean)
    obs = model.policy.obs_to_tensor(np.stack([env.observation_space.sample() for _ in range(64)]))[0]
    before = model.policy.primitive_weights(obs)[0].sum(-1).mean().item()
    model.learn(256)
    after = model.policy.primitive_weights(obs)[0].sum(-1).mean().item()
    assert after < 0.5 * before


def test_selection_trust(tmp_path):
    """
    selection_trust_coef: the samples carry the rollout's alpha (the term is 0 before the first step), the term is
    logged, saved with the model, and it keeps the selection nearer the rollout's through PPO's epochs.
    """

    def drift(coef: float) -> tuple[float, PPO]:
        model = PPO("MlpPolicy", make_vec_env("CartPole-v1", n_envs=2, seed=0), n_steps=64, batch_size=32, n_epochs=10,
                    learning_rate=3e-3, seed=0, selection_trust_coef=coef, reward_share_coef=1.0, reward_share_baseline="none",
                    reward_share_scale="none", policy_kwargs=dict(n_primitives=2, temperature=0.05))  # fmt: skip
        model.learn(128)
        batch = next(model.rollout_buffer.get(None))  # the last rollout's alpha, before its update
        with th.no_grad():
            log_alpha = model.policy.evaluate_primitives(batch.observations, batch.actions.long().flatten(), batch.noise,
                                                         batch.chosen)[0].log_alpha  # fmt: skip
        return selection_trust_loss(log_alpha, batch.old_alphas).item(), model

    free, _ = drift(0.0)
    held, model = drift(10.0)
    assert 0 <= held < 0.5 * free
    assert model.logger.name_to_value["train/selection_trust_loss"] >= 0
    fresh = PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=32, learning_rate=0.0, seed=0,
                policy_kwargs=dict(n_primitives=2, temperature=0.05))  # fmt: skip
    fresh.learn(32)
    batch = next(fresh.rollout_buffer.get(None))
    surrogate = partial(fresh._policy_loss, clip_range=0.2)
    coefs = fresh._loss_coefficients()._replace(selection_trust_coef=1.0)
    assert primitive_losses(fresh.policy, batch, surrogate, coefs)["selection_trust_loss"].item() == pytest.approx(0, abs=1e-6)
    model.save(tmp_path / "trust")
    assert PPO.load(tmp_path / "trust").selection_trust_coef == 10.0
    with pytest.raises(ValueError, match="selection_trust_coef"):
        PPO("MlpPolicy", "CartPole-v1", selection_trust_coef=-0.1)


def test_previous_alphas():
    """The buffer's previous_alphas: alpha of the same env's previous step, zeros at an episode's first step."""
    model = PPO("MlpPolicy", make_vec_env("CartPole-v1", n_envs=2, seed=0), n_steps=64, batch_size=64, n_epochs=1, seed=0,
                coherence_coef=1.0, policy_kwargs=dict(n_primitives=2, temperature=0.01))  # fmt: skip
    model.learn(128)
    buffer = model.rollout_buffer  # flattened by get(): (n_envs * n_steps, K), env-major
    alphas = buffer.alphas.reshape(2, 64, 2)
    previous = buffer.previous_alphas.reshape(2, 64, 2)
    starts = buffer.episode_starts.T.astype(bool)  # not flattened by get(): (n_steps, n_envs)
    np.testing.assert_array_equal(previous[:, 0], 0.0)
    for env in range(2):
        for t in range(1, 64):
            expected = 0.0 if starts[env, t] else alphas[env, t - 1]
            np.testing.assert_allclose(previous[env, t], expected)
    assert model.logger.name_to_value["train/coherence_loss"] > 0
    with pytest.raises(ValueError, match="coherence_coef"):
        PPO("MlpPolicy", "CartPole-v1", coherence_coef=-1.0)
