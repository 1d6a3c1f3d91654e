"""The policy, its distributions and the competitive update terms."""

from functools import partial

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.envs import (
    FakeImageEnv,
    IdentityEnv,
    IdentityEnvBox,
    IdentityEnvMultiBinary,
    IdentityEnvMultiDiscrete,
    SimpleMultiObsEnv,
)

from sb3_primitives import A2C, PPO, InfoBottleneckEnsembleCnnPolicy, InfoBottleneckEnsemblePolicy
from sb3_primitives.common.distributions import DETERMINISTIC_ACTIONS, SELECTION_MODES, PrimitiveMixtureDistribution
from sb3_primitives.common.ensemble import PrimitiveAxis
from sb3_primitives.common.losses import (
    REWARD_SHARE_SCALES,
    a2c_surrogate,
    information_terms,
    isolate,
    isolated_log_prob,
    l_reg_lse_form,
    loss_parts,
    ppo_surrogate,
    primitive_losses,
    reward_share_loss,
)

ACTION_ENVS = {
    "discrete": lambda: IdentityEnv(4, ep_length=20),
    "multidiscrete": lambda: IdentityEnvMultiDiscrete(2, ep_length=20),
    "multibinary": lambda: IdentityEnvMultiBinary(3, ep_length=20),
    "box": lambda: IdentityEnvBox(eps=0.5, ep_length=20),
}


def make_policy(env: gym.Env, **kwargs) -> InfoBottleneckEnsemblePolicy:
    return InfoBottleneckEnsemblePolicy(env.observation_space, env.action_space, lambda _: 1e-3, **kwargs)


def by_primitive(tensor: th.Tensor, axis: PrimitiveAxis, k: int) -> th.Tensor:
    """``tensor`` with its primitives on the first axis: ``(K, groups, ...)``."""
    return tensor.unflatten(axis.dim, (axis.groups, k)).movedim(axis.dim + 1, 0)


def per_primitive_parameters(policy: InfoBottleneckEnsemblePolicy) -> dict[str, tuple[th.Tensor, PrimitiveAxis]]:
    """Parameters that belong to primitives (declared axis, not the learned gate), with their axis."""
    axes = policy.primitive_axes()
    return {
        name: (p, axes[name]) for name, p in policy.named_parameters() if axes[name] is not None and axes[name].role != "gate"
    }


@pytest.mark.parametrize("selection", SELECTION_MODES)
@pytest.mark.parametrize("action_kind", list(ACTION_ENVS))
def test_ratio_is_one_at_zero_lr(selection: str, action_kind: str):
    """The stored encoder noise (and choice) make PPO's ratio exactly 1 before any update."""
    env = ACTION_ENVS[action_kind]()
    model = PPO(
        "MlpPolicy",
        env,
        learning_rate=0.0,
        n_steps=64,
        batch_size=32,
        n_epochs=2,
        seed=1,
        policy_kwargs=dict(n_primitives=3, latent_dim=4, selection=selection, encoder_log_std_init=0.0),  # noise matters
    )
    model.learn(64)
    assert model.logger.name_to_value["train/clip_fraction"] == 0.0
    assert abs(model.logger.name_to_value["train/approx_kl"]) < 1e-6
    # The same samples with fresh noise: the ratio is no longer 1 (what the stored noise prevents).
    batch = next(model.rollout_buffer.get(64))
    actions = batch.actions.long().flatten() if action_kind == "discrete" else batch.actions
    with th.no_grad():
        stored = model.policy.evaluate_primitives(batch.observations, actions, batch.noise, batch.chosen)
        fresh = model.policy.evaluate_primitives(batch.observations, actions, th.randn_like(batch.noise), batch.chosen)
        log_prob_stored = stored[1].combine_log_prob(stored[0].log_alpha, stored[2], batch.chosen)
        log_prob_fresh = fresh[1].combine_log_prob(fresh[0].log_alpha, fresh[2], batch.chosen)
    th.testing.assert_close(log_prob_stored, batch.old_log_prob, rtol=0, atol=1e-5)
    assert (log_prob_fresh - batch.old_log_prob).abs().max() > 1e-3


@pytest.mark.parametrize("selection", SELECTION_MODES)
def test_stock_sb3_ratio_is_one_at_zero_lr(selection: str):
    """With stock SB3 PPO the encoder is noise-free (z = mu), so the ratio stays exact too."""
    from stable_baselines3 import PPO as StockPPO

    with pytest.warns(UserWarning, match="sb3_primitives.PPO"):
        model = StockPPO(
            InfoBottleneckEnsemblePolicy,
            IdentityEnvBox(eps=0.5, ep_length=20),
            learning_rate=0.0,
            n_steps=64,
            batch_size=32,
            n_epochs=2,
            seed=0,
            policy_kwargs=dict(n_primitives=3, latent_dim=4, selection=selection),
        )
        model.learn(64)
    assert model.logger.name_to_value["train/clip_fraction"] == 0.0


def test_stock_sb3_warns():
    from stable_baselines3 import A2C as StockA2C

    with pytest.warns(UserWarning) as record:
        model = StockA2C(InfoBottleneckEnsemblePolicy, "CartPole-v1", n_steps=8, policy_kwargs=dict(n_primitives=2))
        model.learn(64)
    messages = [str(w.message) for w in record if "sb3_primitives.PPO" in str(w.message)]
    assert len(messages) == 1, "the warning is issued once"
    # Our own algorithms never warn.
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        A2C("MlpPolicy", "CartPole-v1", n_steps=8, policy_kwargs=dict(n_primitives=2)).learn(32)


def test_l_reg_identity():
    """sum_k alpha_k L_k == LSE(L) - H(alpha) with alpha = softmax(L) (paper appendix A)."""
    gen = th.Generator().manual_seed(0)
    info_costs = th.rand(64, 5, generator=gen) * 10
    alpha = th.softmax(info_costs, dim=-1)
    _, l_reg = information_terms(info_costs, alpha)
    th.testing.assert_close(l_reg, l_reg_lse_form(info_costs).mean())
    th.testing.assert_close((alpha * info_costs).sum(-1), l_reg_lse_form(info_costs))


def test_reward_share_term():
    """Its gradient raises L_k where the reward is above the baseline; with a constant reward and the mean baseline it
    is zero, without a baseline it raises every L_k (the unbounded race the baseline prevents)."""
    info_costs = th.rand(16, 3, requires_grad=True)
    rewards = th.zeros(16)
    rewards[:4] = 1.0
    reward_share_loss(info_costs, rewards).backward()
    assert (info_costs.grad[:4] < 0).all() and (info_costs.grad[4:] > 0).all()
    for baseline, expect_zero in (("mean", True), ("none", False)):
        info_costs.grad = None
        reward_share_loss(info_costs, th.ones(16), baseline).backward()
        assert (info_costs.grad.abs().max() < 1e-7) == expect_zero
        assert expect_zero or (info_costs.grad < 0).all()
    info_costs.grad = None  # scaled (reward_share_scale="advantage"): CartPole's reward gives exactly 0
    reward_share_loss(info_costs, th.ones(16), "mean", scale=th.tensor(0.3)).backward()
    assert (info_costs.grad == 0).all()


@pytest.mark.parametrize("normalize_advantage", [True, False])
def test_reward_share_scale(normalize_advantage: bool):
    """reward_share_scale="advantage": with normalised advantages, the reward-share term is the raw one divided by
    the total advantage's std (the policy gradient's divisor); without normalisation both scales give the raw term."""
    model = PPO("MlpPolicy", "Pendulum-v1", n_steps=64, batch_size=64, seed=0, normalize_advantage=normalize_advantage)
    model.learn(64)
    batch = next(model.rollout_buffer.get(64))
    terms = {}
    for scale in REWARD_SHARE_SCALES:
        model.reward_share_scale = scale
        with th.no_grad():
            terms[scale] = primitive_losses(model.policy, batch, a2c_surrogate_fn, model._loss_coefficients())
    raw = terms["none"]["reward_share_loss"]
    assert raw.abs() > 0
    divisor = batch.advantages_k.sum(-1).std() + 1e-8 if normalize_advantage else 1.0
    th.testing.assert_close(terms["advantage"]["reward_share_loss"], raw / divisor)
    th.testing.assert_close(terms["advantage"]["policy_loss"], terms["none"]["policy_loss"])
    with pytest.raises(ValueError, match="reward_share_scale"):
        PPO("MlpPolicy", "Pendulum-v1", reward_share_scale="std")


def a2c_surrogate_fn(log_prob_k, old_log_prob, advantages_k):
    return a2c_surrogate(log_prob_k, advantages_k), None


def test_isolate():
    x = th.randn(3, 4, requires_grad=True)
    m = isolate(x)
    th.testing.assert_close(m, x.detach().unsqueeze(1).expand(3, 4, 4))
    m[:, 2, :].sum().backward()
    expected = th.zeros(3, 4)
    expected[:, 2] = 1.0
    th.testing.assert_close(x.grad, expected)


def _batch(policy: InfoBottleneckEnsemblePolicy, env: gym.Env, n: int = 32):
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(n)]))
    with th.no_grad():
        step = policy.act(obs)
    return obs, step.noise, step.actions, step.chosen


@pytest.mark.parametrize("selection", SELECTION_MODES)
@pytest.mark.parametrize("gating", ["information", "learned"])
def test_isolated_gradients(selection: str, gating: str):
    """With only primitive j's advantage non-zero, the policy-gradient term moves only primitive j."""
    th.manual_seed(0)
    env = gym.make("CartPole-v1")
    policy = make_policy(env, n_primitives=4, latent_dim=3, selection=selection, gating=gating)
    obs, noise, actions, chosen = _batch(policy, env)
    outputs, dist, log_pi = policy.evaluate_primitives(obs, actions, noise, chosen)
    log_prob_k = isolated_log_prob(dist, outputs.gate_logits, log_pi, chosen, gating)
    old_log_prob = dist.combine_log_prob(outputs.log_alpha, log_pi, chosen).detach()
    j = 2
    advantages = th.zeros(32, 4)
    advantages[:, j] = th.randn(32)
    # The stored action must come from primitive j for the gradient to reach it in argmax / sample modes.
    if selection != "mixture":
        chosen = th.full_like(chosen, j)
        log_prob_k = isolated_log_prob(dist, outputs.gate_logits, log_pi, chosen, gating)
    loss, _ = ppo_surrogate(log_prob_k, old_log_prob, advantages, clip_range=0.2)
    policy.zero_grad()
    loss.backward()
    moved = 0
    for name, (param, axis) in per_primitive_parameters(policy).items():
        if param.grad is None:
            continue
        grad = by_primitive(param.grad, axis, 4)
        others = th.cat([grad[:j], grad[j + 1 :]])
        assert others.abs().max() == 0, f"{name}: a primitive other than {j} received gradient"
        moved += int(grad[j].abs().max() > 0)
    assert moved > 0, "primitive j received no gradient"


@pytest.mark.parametrize("selection", SELECTION_MODES)
@pytest.mark.parametrize("gating", ["information", "learned"])
def test_isolated_gradients_without_split_equal_joint(selection: str, gating: str):
    """reward_split=False: every primitive with the total advantage gives exactly the joint gradient."""
    th.manual_seed(1)
    env = gym.make("CartPole-v1")
    policy = make_policy(env, n_primitives=3, latent_dim=2, selection=selection, gating=gating)
    obs, noise, actions, chosen = _batch(policy, env)
    advantages = th.randn(32)

    def grads(isolated: bool) -> dict[str, th.Tensor]:
        policy.zero_grad()
        outputs, dist, log_pi = policy.evaluate_primitives(obs, actions, noise, chosen)
        if isolated:
            log_prob = isolated_log_prob(dist, outputs.gate_logits, log_pi, chosen, gating)
            loss = a2c_surrogate(log_prob, advantages.unsqueeze(-1).expand(-1, 3))
        else:
            log_prob = dist.combine_log_prob(outputs.log_alpha, log_pi, chosen).unsqueeze(-1)
            loss = a2c_surrogate(log_prob, advantages.unsqueeze(-1))
        loss.backward()
        return {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}

    joint, iso = grads(False), grads(True)
    # (A learned gate is no primitive's: it is live in all K rows, so the algorithm takes the joint path instead.)
    assert iso.keys() == joint.keys()
    for name in per_primitive_parameters(policy):
        if name in joint:
            th.testing.assert_close(iso[name], joint[name], msg=name)


def test_encoder_init_gain():
    """With the linear mean layer, its small default gain starts every L_k near 0 (alpha uniform); a gain of 1 does not."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(64)]))
    linear = dict(n_primitives=4, encoder_mean="linear", encoder_log_std_init=0.0)
    small = make_policy(env, **linear).primitive_weights(obs)
    large = make_policy(env, **linear, encoder_init_gain=1.0).primitive_weights(obs)
    assert small[0].max() < 0.01 and (small[1] - 0.25).abs().max() < 1e-2
    assert large[0].mean() > 10 * small[0].mean()


def test_encoder_signal_dominates_noise_at_init():
    """The defaults (the trunk's output as mu, sigma_0 = e^-3): the state's signal in z is larger than its noise; the
    0.2 defaults (linear mean layer with gain 0.01, sigma_0 = 1) start at the saddle of a near-zero mean under unit
    noise (ratio ~1e-2)."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(256)]))

    def signal_to_noise(**kwargs) -> float:
        th.manual_seed(0)
        with th.no_grad():
            outputs = make_policy(env, n_primitives=4, **kwargs).primitive_forward(obs, None)
        signal = outputs.mean.std(0).mean()  # how much mu varies with the state
        noise = outputs.log_std.exp().mean()
        return float(signal / noise)

    assert signal_to_noise() > 3.0
    assert signal_to_noise(encoder_mean="linear", encoder_init_gain=2**0.5) > 3.0
    assert signal_to_noise(encoder_mean="linear", encoder_log_std_init=0.0) < 0.05


def test_information_cost_mean_is_sum_over_latent_dim():
    """information_cost="mean": L_k is the summed KL divided by d, and alpha = softmax of it (same parameters)."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(16)]))
    th.manual_seed(0)
    mean_policy = make_policy(env, n_primitives=3, net_arch=[32])
    summed = make_policy(env, n_primitives=3, net_arch=[32], information_cost="sum")
    summed.load_state_dict(mean_policy.state_dict())
    with th.no_grad():
        costs_mean, alpha_mean = mean_policy.primitive_weights(obs)
        costs_sum, alpha_sum = summed.primitive_weights(obs)
    th.testing.assert_close(costs_mean * 32, costs_sum)
    th.testing.assert_close(alpha_mean, th.softmax(costs_mean, dim=-1))
    th.testing.assert_close(alpha_sum, th.softmax(costs_sum, dim=-1))


@pytest.mark.parametrize("action_kind", list(ACTION_ENVS))
def test_encoder_mean_trunk_is_stock_policy(action_kind: str):
    """encoder_mean="trunk": one primitive with the noise-free encoder is SB3's MlpPolicy (the same trunk and action
    head give the same action distribution); latent_dim defaults to the trunk's width and the encoder layer gives only
    the log-std."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    env = ACTION_ENVS[action_kind]()
    policy = make_policy(env, n_primitives=1, encoder_mean="trunk", net_arch=[32, 24])
    assert policy.latent_dim == 24 and policy.ensemble.encoder.weight.shape == (1, 24, 24)
    stock = ActorCriticPolicy(env.observation_space, env.action_space, lambda _: 1e-3, net_arch=[32, 24])
    ensemble = policy.ensemble
    with th.no_grad():  # stock's policy MLP and action head into primitive 0 (rows [0, K) of the fused trunk)
        stock_layers = [m for m in stock.mlp_extractor.policy_net if isinstance(m, th.nn.Linear)]
        ours = [m for m in ensemble.trunk if hasattr(m, "weight")]
        for theirs, mine in zip(stock_layers, ours, strict=True):
            mine.weight[0].copy_(theirs.weight.T)
            mine.bias[0].copy_(theirs.bias)
        ensemble.action_net.weight[0].copy_(stock.action_net.weight.T)
        ensemble.action_net.bias[0].copy_(stock.action_net.bias)
        if action_kind == "box":
            ensemble.log_std[0].copy_(stock.log_std)
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(16)]), dtype=th.float32)
    actions = th.as_tensor(np.stack([env.action_space.sample() for _ in range(16)]), dtype=th.float32)
    with th.no_grad(), pytest.warns(UserWarning, match="does not store the encoder noise"):
        _, stock_log_prob, stock_entropy = stock.evaluate_actions(obs, actions)
        _, log_prob, entropy = policy.evaluate_actions(obs, actions)  # SB3's entry point: z = mu
    th.testing.assert_close(log_prob, stock_log_prob)
    th.testing.assert_close(entropy, stock_entropy)
    # The linear mean layer is an extra layer: the same copy does not give stock's distribution.
    linear = make_policy(env, n_primitives=1, net_arch=[32, 24], latent_dim=24)
    assert linear.ensemble.encoder.weight.shape == (1, 24, 48)


def test_encoder_mean_trunk_trains_and_loads(tmp_path):
    """encoder_mean="trunk" with K=4: L_k is the KL of the trunk's output, finite; save / load keeps the option."""
    model = A2C("MlpPolicy", "CartPole-v1", n_steps=8, policy_kwargs=dict(encoder_mean="trunk", encoder_log_std_init=-3))
    model.learn(64)
    obs = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(8)]))
    costs, _ = model.policy.primitive_weights(obs)
    assert th.isfinite(costs).all() and costs.shape == (8, 4)
    model.save(tmp_path / "m.zip")
    loaded = A2C.load(tmp_path / "m.zip")
    assert loaded.policy.encoder_mean == "trunk" and loaded.policy.latent_dim == 64
    th.testing.assert_close(loaded.policy.primitive_weights(obs)[0], costs)


def test_information_gating_is_softmax_of_costs():
    env = gym.make("CartPole-v1")
    policy = make_policy(env, n_primitives=3, temperature=0.5)
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(8)]))
    costs, alpha = policy.primitive_weights(obs)
    th.testing.assert_close(alpha, th.softmax(costs / 0.5, dim=-1))
    assert th.all(costs >= 0)


def test_info_costs_stay_finite():
    env = gym.make("CartPole-v1")
    policy = make_policy(env, n_primitives=2)
    with th.no_grad():
        d = policy.latent_dim
        policy.ensemble.encoder.weight[..., d:].fill_(1e4)  # log-std
        policy.ensemble.encoder.bias[..., d:].fill_(1e4)
        policy.ensemble.encoder.weight[..., :d].fill_(1e3)  # mean
        policy.ensemble.encoder.bias[..., :d].fill_(1e3)
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(8)]))
    outputs = policy.primitive_forward(obs, policy.sample_noise(8))
    assert th.isfinite(outputs.info_costs).all() and th.isfinite(outputs.log_alpha).all()


@pytest.mark.parametrize("action_kind", list(ACTION_ENVS))
@pytest.mark.parametrize("selection", SELECTION_MODES)
def test_distribution_log_prob_matches_sampling(action_kind: str, selection: str):
    """Mixture log-probs are normalised: for a Discrete space, exp(log_prob) sums to 1 over the actions."""
    env = ACTION_ENVS[action_kind]()
    policy = make_policy(env, n_primitives=3, selection=selection)
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(5)]))
    dist = policy.get_distribution(obs)
    actions = dist.get_actions()
    log_prob = dist.log_prob(actions)
    entropy = dist.entropy()
    assert log_prob.shape == (5,) and entropy.shape == (5,)
    assert th.isfinite(log_prob).all() and th.isfinite(entropy).all()
    if action_kind == "discrete":
        n = env.action_space.n
        total = sum(dist.log_prob(th.full((5,), a)).exp() for a in range(n))
        if selection != "argmax":
            th.testing.assert_close(total, th.ones(5))


def test_mixture_categorical_entropy_is_exact():
    env = IdentityEnv(5)
    policy = make_policy(env, n_primitives=3, selection="mixture")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(4)]))
    dist = policy.get_distribution(obs)
    probs = th.stack([dist.log_prob(th.full((4,), a)).exp() for a in range(5)], dim=-1)
    th.testing.assert_close(dist.entropy(), -(probs * probs.log()).sum(-1))


@pytest.mark.parametrize(
    "make_env, policy",
    [
        (lambda: SimpleMultiObsEnv(random_start=False), "MultiInputPolicy"),
        (lambda: FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=True), "CnnPolicy"),
        (lambda: gym.make("FrozenLake-v1"), "MlpPolicy"),  # Discrete observations
    ],
)
@pytest.mark.parametrize("algo", [PPO, A2C])
def test_observation_spaces(make_env, policy: str, algo):
    kwargs = dict(n_steps=16, batch_size=16) if algo is PPO else dict(n_steps=4)
    model = algo(policy, make_env(), policy_kwargs=dict(n_primitives=2, latent_dim=4), **kwargs)
    model.learn(32)
    action, _ = model.predict(model.get_env().reset(), deterministic=True)
    assert model.get_env().action_space.contains(action[0])


@pytest.mark.parametrize("share_features_extractor", [True, False])
@pytest.mark.parametrize("share_primitive_trunk", [True, False])
def test_extractor_layouts(share_features_extractor: bool, share_primitive_trunk: bool):
    env = SimpleMultiObsEnv(random_start=False)
    model = PPO(
        "MultiInputPolicy",
        env,
        n_steps=16,
        batch_size=16,
        policy_kwargs=dict(
            n_primitives=3, share_features_extractor=share_features_extractor, share_primitive_trunk=share_primitive_trunk
        ),
    )
    expected = (1 if share_primitive_trunk else 3) * (1 if share_features_extractor else 2)
    assert model.policy.features_extractor.n == expected
    stacked = list(model.policy.features_extractor.stacked_params.values())
    assert stacked and all(p.shape[0] == expected for p in stacked)
    model.learn(32)


def test_fused_trunks_shared_input_same_as_copied_input():
    """Per-primitive features read by both trunks: the regrouped first layer gives the copied input's outputs and
    gradients."""
    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=True)
    kwargs = dict(n_primitives=3, net_arch=[16, 16])
    ensemble = PPO("CnnPolicy", env, n_steps=16, batch_size=16, policy_kwargs=kwargs).policy.ensemble
    assert ensemble.fused_trunks and ensemble.n_copies == 1
    features = th.randn(3, 5, ensemble.features_dim, requires_grad=True)
    copied = features.detach().clone().requires_grad_(True)
    fast = th.cat(ensemble._fused_trunks(features, features))
    slow = ensemble.trunk(th.cat([copied, copied]))
    th.testing.assert_close(fast, slow)
    weights = th.randn_like(fast)
    grads = th.autograd.grad((fast * weights).sum(), [features, ensemble.trunk[0].weight, ensemble.trunk[0].bias])
    expected = th.autograd.grad((slow * weights).sum(), [copied, ensemble.trunk[0].weight, ensemble.trunk[0].bias])
    for grad, reference in zip(grads, expected):
        th.testing.assert_close(grad, reference)


def test_tanh_is_torch_tanh():
    """The trunks' tanh (2 sigmoid(2x) - 1 on CPU float32) is torch.tanh to 2e-7, with tanh's gradient; the rollout's
    path (no autograd) gives the update's bits; float64 and vmap are served; BatchedMLP builds it for nn.Tanh only."""
    from sb3_primitives.common.torch_layers import BatchedMLP, Tanh, tanh

    x = th.cat([th.linspace(-30.0, 30.0, 200_001), th.tensor([0.0, 1e-8, -1e-6, 88.0, -104.0])])
    assert (tanh(x) - th.tanh(x)).abs().max() <= 2e-7 and th.isfinite(tanh(x)).all()
    x64 = x.double()
    assert th.equal(tanh(x64), th.tanh(x64))  # float64: torch's own
    leaf = th.randn(4, 64, 16, requires_grad=True)
    y = tanh(leaf)
    (grad,) = th.autograd.grad(y, leaf, th.ones_like(y), create_graph=True)
    th.testing.assert_close(grad, 1 - th.tanh(leaf) ** 2, atol=5e-7, rtol=0)
    (second,) = th.autograd.grad(grad.sum(), leaf)  # double backward (tanh_backward's own)
    th.testing.assert_close(second, -2 * th.tanh(leaf) * (1 - th.tanh(leaf) ** 2), atol=2e-6, rtol=0)
    with th.inference_mode():
        assert th.equal(tanh(leaf.detach()), y.detach())  # a rollout's activations are the update's
    th.testing.assert_close(th.func.vmap(tanh)(leaf.detach()), th.tanh(leaf.detach()), atol=2e-7, rtol=0)
    mlp = BatchedMLP(3, 5, [8, 8], th.nn.Tanh)
    assert all(isinstance(m, Tanh) and isinstance(m, th.nn.Tanh) for m in mlp if not hasattr(m, "weight"))
    assert not any(isinstance(m, Tanh) for m in BatchedMLP(3, 5, [8], th.nn.ReLU))


def test_extractor_instances_are_independent():
    """Each primitive owns its extractor: different initial weights, different features."""
    env = FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=True)
    policy = PPO("CnnPolicy", env, n_steps=16, batch_size=16, policy_kwargs=dict(n_primitives=2)).policy
    assert isinstance(policy, InfoBottleneckEnsembleCnnPolicy)
    obs = policy.obs_to_tensor(policy.observation_space.sample())[0].float()
    features = policy.features_extractor(obs / 255.0)
    assert features.shape[0] == 2 and not th.allclose(features[0], features[1])


@pytest.mark.parametrize(
    "kwargs, error",
    [
        (dict(n_primitives=0), "n_primitives"),
        (dict(n_primitives=2.5), "n_primitives"),
        (dict(latent_dim=0), "latent_dim"),
        (dict(selection="best"), "selection"),
        (dict(gating="meta"), "gating"),
        (dict(temperature=0.0), "temperature"),
        (dict(temperature=-1.0), "temperature"),
        (dict(temperature=float("nan")), "temperature"),
        (dict(temperature="sharp"), "temperature"),
        (dict(target_alpha_entropy=1.0), "target_alpha_entropy"),
        (dict(encoder_log_std_clamp="tanh"), "encoder_log_std_clamp"),
        (dict(selection_gradient="gate"), "selection_gradient"),
        (dict(deterministic_action="median"), r"deterministic_action must be one of \('argmax', 'mean', 'mode'\)"),
        (dict(target_alpha_entropy_warmup=1.5), "target_alpha_entropy_warmup"),
        (dict(decoder_net_arch=[0]), "decoder_net_arch"),
        (dict(encoder_init_gain=0.0), "encoder_init_gain"),
        (dict(encoder_mean="mlp"), "encoder_mean"),
        (dict(information_cost="max"), "information_cost"),
        (dict(encoder_mean="trunk", latent_dim=8), "latent_dim=8"),
        (dict(encoder_mean="trunk", net_arch=[]), "encoder_mean='trunk'"),
    ],
)
def test_bad_arguments(kwargs: dict, error: str):
    with pytest.raises(ValueError, match=error):
        PPO("MlpPolicy", "CartPole-v1", policy_kwargs=kwargs)


def test_bad_arguments_algorithm():
    with pytest.raises(ValueError, match="use_sde"):
        PPO("MlpPolicy", "Pendulum-v1", use_sde=True)
    with pytest.raises(ValueError, match="use_sde"):
        make_policy(gym.make("Pendulum-v1"), use_sde=True)
    with pytest.raises(ValueError, match="beta_ind"):
        PPO("MlpPolicy", "CartPole-v1", beta_ind=-0.1)
    with pytest.raises(ValueError, match="beta_reg"):
        A2C("MlpPolicy", "CartPole-v1", beta_reg=float("inf"))
    with pytest.raises(ValueError, match="reward_share_coef"):
        A2C("MlpPolicy", "CartPole-v1", reward_share_coef=-1)
    with pytest.raises(ValueError, match="balance_coef"):
        PPO("MlpPolicy", "CartPole-v1", balance_coef=-1.0)
    with pytest.raises(ValueError, match="balance_horizon"):
        A2C("MlpPolicy", "CartPole-v1", balance_horizon=0)
    with pytest.raises(ValueError, match="selection_grad_ratio"):
        PPO("MlpPolicy", "CartPole-v1", selection_grad_ratio=0.0)
    with pytest.raises(ValueError, match="reward_share_baseline"):
        PPO("MlpPolicy", "CartPole-v1", reward_share_baseline="median")
    with pytest.raises(TypeError, match="reward_split"):
        A2C("MlpPolicy", "CartPole-v1", reward_split="yes")
    with pytest.raises(TypeError, match="InfoBottleneckEnsemblePolicy"):
        from stable_baselines3.common.policies import ActorCriticPolicy

        PPO(ActorCriticPolicy, "CartPole-v1")
    for action_space in (spaces.Dict({"a": spaces.Discrete(2)}), spaces.Tuple((spaces.Discrete(2),))):
        with pytest.raises(TypeError, match="action_space"):
            InfoBottleneckEnsemblePolicy(spaces.Box(-1, 1, (3,)), action_space, lambda _: 1e-3)


def test_normalize_advantages():
    """shared: the normalised totals are SB3's normalised advantage; per_primitive: every column has unit scale."""
    from sb3_primitives.common.losses import normalize_advantages

    th.manual_seed(0)
    advantages_k = th.randn(64, 3) * th.tensor([1.0, 0.1, 5.0]) + 2.0
    total = advantages_k.sum(-1)
    shared = normalize_advantages(advantages_k, "shared")
    th.testing.assert_close(shared.sum(-1), (total - total.mean()) / (total.std() + 1e-8))
    per = normalize_advantages(advantages_k, "per_primitive")
    th.testing.assert_close(per.mean(0), th.zeros(3), atol=1e-6, rtol=0)
    th.testing.assert_close(per.std(0), th.ones(3), atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="advantage_normalization"):
        PPO("MlpPolicy", "CartPole-v1", advantage_normalization="own")


def test_encoder_log_std_max():
    """Default: the encoder's log-std never exceeds its initial value (the noise cannot drown the trunk's signal), so
    L_k per dimension keeps the floor 0.5 (sigma_0^2 - 1) - log sigma_0; below the clamp the log-std still learns."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(16)]))
    policy = make_policy(env, n_primitives=2, net_arch=[8])
    assert policy.encoder_log_std_max == policy.encoder_log_std_init == -3.0
    wide = make_policy(env, n_primitives=2, net_arch=[8], encoder_log_std_max=2.0)
    wide.load_state_dict(policy.state_dict())
    with th.no_grad():
        for p in (policy, wide):
            p.ensemble.encoder.bias.copy_(th.tensor([[1.0] * 4 + [-5.0] * 4, [-5.0] * 8]))  # log-std 1 / -5
        clamped, free = policy.ensemble(obs), wide.ensemble(obs)
    assert clamped.log_std.max() <= -3.0 and free.log_std.max() > 0.5
    th.testing.assert_close(clamped.log_std[:, 1], free.log_std[:, 1])  # below the clamp: unchanged
    floor = 0.5 * (np.exp(-6.0) - 1) + 3.0
    assert clamped.info_costs.min() >= floor - 1e-6
    # below the clamp, the information cost's gradient reaches the log-std layer
    policy.zero_grad()
    policy.ensemble(obs).info_costs[:, 1].sum().backward()
    assert policy.ensemble.encoder.bias.grad[1].abs().min() > 0


def test_selection_temperature():
    """The bisection finds the tau at which the mean entropy of softmax(L / tau) is the target."""
    from sb3_primitives.common.losses import selection_temperature

    th.manual_seed(0)
    costs = th.randn(500, 3) * 0.05 + 2.5
    for fraction in (0.1, 0.5, 0.9):
        target = fraction * np.log(3)
        tau = selection_temperature(costs, target)
        log_alpha = th.log_softmax(costs / tau, dim=-1)
        assert float(-(log_alpha.exp() * log_alpha).sum(-1).mean()) == pytest.approx(target, rel=1e-4)
    # A larger spread of the costs needs a proportionally larger tau for the same sharpness
    tau = selection_temperature(costs, 0.3)
    assert selection_temperature(10.0 * costs, 0.3) == pytest.approx(10.0 * tau, rel=1e-3)
    # Equal costs: no tau sharpens them; the bound is returned
    assert selection_temperature(th.full((10, 2), 2.5), 0.1, low=1e-3) == 1e-3


def test_balance_loss():
    from sb3_primitives.common.losses import balance_loss

    one_primitive = th.tensor([[1.0, 0.0], [1.0, 0.0]])
    assert balance_loss(one_primitive).item() == pytest.approx(np.log(2))
    split = th.tensor([[1.0, 0.0], [0.0, 1.0]])  # sharp and balanced: no cost (the per-state entropy is not taxed)
    assert balance_loss(split).item() == pytest.approx(0.0, abs=1e-6)
    assert balance_loss(th.full((4, 3), 1 / 3)).item() == pytest.approx(0.0, abs=1e-6)
    # Its gradient lowers the over-used primitive's logit
    logits = th.tensor([[2.0, 0.0], [1.0, 0.0]], requires_grad=True)
    balance_loss(th.softmax(logits, -1)).backward()
    assert (logits.grad[:, 0] > 0).all() and (logits.grad[:, 1] < 0).all()


def test_balance_loss_running_usage():
    """balance_horizon > 1: the balance of the running usage; rate 1 or no usage is the batch's own balance."""
    from sb3_primitives.common.losses import balance_loss

    batch = th.tensor([[0.9, 0.1], [0.8, 0.2], [0.7, 0.3]])
    assert balance_loss(batch, th.tensor([0.2, 0.8]), 1.0).item() == balance_loss(batch).item()
    # p = 0.9 * usage + 0.1 * mean_B alpha = (0.5, 0.5): no cost, though the batch alone is unbalanced
    usage = th.tensor([(0.5 - 0.1 * 0.8) / 0.9, (0.5 - 0.1 * 0.2) / 0.9])
    assert balance_loss(batch, usage, 0.1).item() == pytest.approx(0.0, abs=1e-6)
    assert balance_loss(batch).item() > 0.1

    def logit_gradient(usage: th.Tensor | None, rate: float) -> th.Tensor:
        logits = th.zeros(4, 2, requires_grad=True)
        balance_loss(th.softmax(logits, -1), usage, rate).backward()
        assert logits.grad is not None
        return logits.grad[:, 0]

    # A uniform batch against a long run that over-used primitive 0: its logit goes down, and the gradient depends
    # on p only, not on the rate (p = (0.64, 0.36) in both: u = (0.64 - 0.5 r) / (1 - r))
    assert (logit_gradient(th.tensor([0.65, 0.35]), 0.1) > 0).all()
    usage_at = {rate: th.tensor([(0.64 - 0.5 * rate) / (1 - rate), (0.36 - 0.5 * rate) / (1 - rate)]) for rate in (0.5, 0.1)}
    th.testing.assert_close(logit_gradient(usage_at[0.5], 0.5), logit_gradient(usage_at[0.1], 0.1))
    assert (logit_gradient(usage_at[0.1], 0.1) > 0).all()


def test_balance_horizon_running_usage_trains_and_saves(tmp_path):
    """The running usage takes each rollout's mean alpha at rate 1 / horizon, and is saved with the model."""
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=32, n_epochs=1, seed=0, balance_coef=1.0,
                balance_horizon=4, policy_kwargs=dict(n_primitives=3))  # fmt: skip
    assert model.balance_usage is None and model._running_usage().tolist() == pytest.approx([1 / 3] * 3)
    model.learn(32)
    first = model.rollout_buffer.alphas.reshape(-1, 3).mean(0)
    np.testing.assert_allclose(model.balance_usage, 0.75 / 3 + 0.25 * first, rtol=1e-6)
    model.learn(32, reset_num_timesteps=False)
    second = model.rollout_buffer.alphas.reshape(-1, 3).mean(0)
    np.testing.assert_allclose(model.balance_usage, 0.75 * (0.75 / 3 + 0.25 * first) + 0.25 * second, rtol=1e-5)
    assert model.balance_usage.sum() == pytest.approx(1.0)
    model.save(tmp_path / "horizon")
    loaded = PPO.load(tmp_path / "horizon")
    assert loaded.balance_horizon == 4
    np.testing.assert_array_equal(loaded.balance_usage, model.balance_usage)
    default = A2C("MlpPolicy", "CartPole-v1", n_steps=8, balance_coef=1.0, policy_kwargs=dict(n_primitives=2))
    default.learn(16)
    assert default.balance_horizon == 1 and default.balance_usage is None and default._running_usage() is None


def test_selection_grad_ratio(tmp_path):
    """
    The loss is SB3's terms plus the selection's; with selection_grad_ratio c the selection's gradient is scaled to at
    most c times SB3's terms' norm, added, and the sum clipped to max_grad_norm (the option is saved with the model).
    """
    competition = dict(balance_coef=1.0, coherence_coef=0.3, balance_horizon=4,
                       policy_kwargs=dict(n_primitives=2, temperature="auto"))  # fmt: skip
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, max_grad_norm=0.5,
                selection_grad_ratio=0.01, **competition)  # fmt: skip
    model.learn(128)  # a sharp tau after the first rollout, a filled buffer with previous alphas
    batch = next(model.rollout_buffer.get(64))
    surrogate = partial(model._policy_loss, clip_range=0.2)
    losses = primitive_losses(model.policy, batch, surrogate, model._loss_coefficients())
    assert losses["coherence_loss"].item() > 1e-3 and losses["balance_loss"].item() > 0
    sb3_terms, selection_terms = loss_parts(losses, model._loss_coefficients())
    th.testing.assert_close(sb3_terms + selection_terms, losses["loss"])
    params = list(model.policy.parameters())

    def grads(loss: th.Tensor) -> tuple[list[th.Tensor], float]:
        found = th.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
        found = [th.zeros_like(p) if g is None else g for p, g in zip(params, found)]
        return found, float(th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in found])))

    (sb3, sb3_norm), (selection, selection_norm) = grads(sb3_terms), grads(selection_terms)
    assert selection_norm > 0.01 * sb3_norm  # the cap acts here
    total = [a + b * 0.01 * sb3_norm / selection_norm for a, b in zip(sb3, selection)]
    total_norm = float(th.linalg.vector_norm(th.stack([th.linalg.vector_norm(g) for g in total])))
    assert total_norm > 0.5  # and so does the clip
    expected = [g * 0.5 / (total_norm + 1e-6) for g in total]
    # the update's own path: the selection's gradient apart, backward of SB3's terms, then _clip_with_selection
    selection_grads = list(th.autograd.grad(selection_terms, params, retain_graph=True, allow_unused=True))
    model.policy.optimizer.zero_grad()
    sb3_terms.backward()
    model._clip_with_selection(selection_grads)
    for param, grad in zip(params, expected):
        th.testing.assert_close(th.zeros_like(param) if param.grad is None else param.grad, grad, rtol=1e-4, atol=1e-8)
    # training takes that path (a different update from the plain loss's) and the option is saved
    plain = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, **competition)
    capped = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=1, seed=0, selection_grad_ratio=0.01,
                 **competition)  # fmt: skip
    plain.learn(128)
    capped.learn(128)
    state_a, state_b = plain.policy.state_dict(), capped.policy.state_dict()
    assert any(not th.equal(state_a[key], state_b[key]) for key in state_a)
    assert all(th.isfinite(value).all() for value in state_b.values())
    capped.save(tmp_path / "capped")
    assert PPO.load(tmp_path / "capped").selection_grad_ratio == 0.01
    assert plain.selection_grad_ratio is None
    from sb3_primitives import RecurrentPrimitivesPPO

    for algo in (A2C, RecurrentPrimitivesPPO):  # the same update (PrimitivesOnPolicyMixin.train)
        extra = dict(batch_size=16) if algo is RecurrentPrimitivesPPO else {}
        other = algo("MlpPolicy", "CartPole-v1", n_steps=16, seed=0, selection_grad_ratio=1.0, **extra, **competition)
        other.learn(48)
        assert other.selection_grad_ratio == 1.0
        assert all(th.isfinite(value).all() for value in other.policy.state_dict().values())


def test_auto_temperature_trains_saves_and_loads(tmp_path):
    """temperature="auto": tau is set between rollouts to meet the target entropy, logged, and saved with the model."""
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, n_epochs=2, seed=0, balance_coef=0.5,
                policy_kwargs=dict(n_primitives=2, temperature="auto", target_alpha_entropy=0.3))  # fmt: skip
    ensemble = model.policy.ensemble
    assert ensemble.log_temperature.item() == 0.0
    model.learn(256)
    tau = ensemble.log_temperature.exp().item()
    assert tau != 1.0 and model.logger.name_to_value["train/temperature"] == pytest.approx(tau)
    assert "train/balance_loss" in model.logger.name_to_value
    # The last rollout's costs at this tau have the target entropy
    costs = th.as_tensor(model.rollout_buffer.info_costs.reshape(-1, 2))
    log_alpha = th.log_softmax(costs / tau, dim=-1)
    assert float(-(log_alpha.exp() * log_alpha).sum(-1).mean()) == pytest.approx(0.3 * np.log(2), rel=1e-3)
    # The selection uses it
    obs = model.policy.obs_to_tensor(model.observation_space.sample())[0]
    outputs = ensemble(obs)
    th.testing.assert_close(outputs.gate_logits, outputs.info_costs / tau, rtol=1e-5, atol=1e-6)
    model.save(tmp_path / "auto")
    loaded = PPO.load(tmp_path / "auto")
    assert loaded.policy.temperature == "auto" and loaded.balance_coef == 0.5
    assert loaded.policy.ensemble.log_temperature.exp().item() == pytest.approx(tau)
    assert loaded.policy.target_alpha_entropy == 0.3
    assert model.policy.primitive_axes()["ensemble.log_temperature"] is None


def test_encoder_log_std_soft_clamp():
    """soft: below the ceiling everywhere, and a gradient reaches the log-std layer above it (hard: none)."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(16)]))
    for clamp, has_gradient in (("hard", False), ("soft", True)):
        policy = make_policy(env, n_primitives=2, net_arch=[8], encoder_log_std_clamp=clamp)
        with th.no_grad():
            policy.ensemble.encoder.bias.fill_(1.0)  # raw log-std far above the ceiling -3
        outputs = policy.ensemble(obs)
        assert outputs.log_std.max() <= -3.0
        policy.zero_grad()
        outputs.info_costs.sum().backward()
        assert (policy.ensemble.encoder.bias.grad.abs().min() > 0) == has_gradient


def test_coherence_loss():
    from sb3_primitives.common.losses import coherence_loss

    previous = th.tensor([[1.0, 0.0], [0.0, 0.0], [0.5, 0.5]])  # the second step has no predecessor
    same = th.tensor([[1.0 - 1e-6, 1e-6], [0.3, 0.7], [0.5, 0.5]]).log()
    assert coherence_loss(same, previous).item() == pytest.approx(0.0, abs=1e-5)
    other = th.tensor([[0.2, 0.8], [0.9, 0.1], [0.5, 0.5]]).log()
    assert coherence_loss(other, previous).item() == pytest.approx(-np.log(0.2) / 2, rel=1e-5)  # mean over 2 steps
    assert coherence_loss(other, th.zeros(3, 2)).item() == 0.0
    logits = th.zeros(1, 2, requires_grad=True)
    coherence_loss(th.log_softmax(logits, -1), th.tensor([[1.0, 0.0]])).backward()
    assert logits.grad[0, 0] < 0 < logits.grad[0, 1]  # toward the previous step's primitive


def test_selection_trust_loss():
    from sb3_primitives.common.losses import selection_trust_loss

    old = th.tensor([[0.9, 0.1], [0.5, 0.5]])
    assert selection_trust_loss(old.log(), old).item() == pytest.approx(0.0, abs=1e-6)
    new = th.tensor([[0.5, 0.5], [0.5, 0.5]])
    expected = (0.9 * np.log(0.9 / 0.5) + 0.1 * np.log(0.1 / 0.5)) / 2  # KL(old || new), mean over the batch
    assert selection_trust_loss(new.log(), old).item() == pytest.approx(expected, rel=1e-5)
    one_hot = th.tensor([[1.0, 0.0]])  # a zero in alpha_old: finite
    assert selection_trust_loss(th.log_softmax(th.zeros(1, 2), -1), one_hot).item() == pytest.approx(np.log(2), rel=1e-5)
    logits = th.zeros(1, 2, requires_grad=True)
    selection_trust_loss(th.log_softmax(logits, -1), th.tensor([[0.8, 0.2]])).backward()
    assert logits.grad[0, 0] < 0 < logits.grad[0, 1]  # back toward the rollout's selection


def test_selection_gradient_encoder():
    """selection_gradient="encoder": the same alpha, but the selection's gradient reaches only the log-std layer."""
    env = gym.make("CartPole-v1")
    obs = th.as_tensor(np.stack([env.observation_space.sample() for _ in range(16)]))
    full = make_policy(env, n_primitives=2, net_arch=[8])
    encoder_only = make_policy(env, n_primitives=2, net_arch=[8], selection_gradient="encoder")
    encoder_only.load_state_dict(full.state_dict())
    with th.no_grad():  # a log-std below the ceiling, so that the clamp passes gradients
        for p in (full, encoder_only):
            p.ensemble.encoder.bias.fill_(-4.0)
    out_full, out_encoder = full.ensemble(obs), encoder_only.ensemble(obs)
    th.testing.assert_close(out_full.gate_logits, out_encoder.gate_logits)
    th.testing.assert_close(out_full.info_costs, out_encoder.info_costs)

    def moved(parameter: th.Tensor) -> bool:
        return parameter.grad is not None and bool(parameter.grad.abs().sum() > 0)

    for policy, outputs, trunk_moves in ((full, out_full, True), (encoder_only, out_encoder, False)):
        policy.zero_grad()
        outputs.log_alpha[:, 0].sum().backward()
        assert moved(policy.ensemble.trunk[0].weight) == trunk_moves
        assert moved(policy.ensemble.encoder.weight)
    # The information terms still reach the trunk (the bottleneck compresses the features)
    encoder_only.zero_grad()
    encoder_only.ensemble(obs).info_costs.sum().backward()
    assert moved(encoder_only.ensemble.trunk[0].weight)


def test_presets():
    from sb3_primitives.presets import PRESETS, preset

    assert preset("default") == {}
    paper = preset("paper", policy_kwargs=dict(n_primitives=2))
    assert paper["policy_kwargs"] == dict(
        encoder_mean="linear", information_cost="sum", encoder_log_std_max=2.0, n_primitives=2
    )
    assert paper["reward_split"] is True and paper["reward_share_coef"] == 1.0
    competition = preset("competition", policy_kwargs=dict(target_alpha_entropy=0.1))
    assert competition["policy_kwargs"]["target_alpha_entropy"] == 0.1  # the caller's keys win
    assert PRESETS["competition"]["policy_kwargs"]["target_alpha_entropy"] == 0.2  # a copy: the preset is unchanged
    assert competition["balance_horizon"] == 50 and competition["balance_coef"] == 1.0
    assert competition["selection_grad_ratio"] == 1.0
    for name in PRESETS:
        model = PPO("MlpPolicy", "CartPole-v1", n_steps=32, batch_size=32, n_epochs=1, **preset(name, dict(n_primitives=2)))
        model.learn(64)
        assert model.policy.n_primitives == 2
    with pytest.raises(ValueError, match="preset must be one of"):
        preset("sharp")


def mixture(
    means: list, alphas: list, stds: list, selection: str = "mixture", rule: str = "argmax"
) -> PrimitiveMixtureDistribution:
    """A Box mixture of one state: K primitives with these Gaussian means, selection weights and stds (K, D)."""
    means_t = th.tensor([means], dtype=th.float32)  # (1, K, D)
    space = spaces.Box(-10.0, 10.0, (means_t.shape[-1],))
    distribution = PrimitiveMixtureDistribution(space, selection, rule)
    log_alpha = th.tensor([alphas], dtype=th.float32).log()
    return distribution.proba_distribution(means_t, log_alpha, th.tensor(stds, dtype=th.float32).log())


def test_deterministic_action_rules():
    """Two primitives, means 0 and 3, alpha 0.4 / 0.6, stds 0.1 / 2: argmax acts 3, mean 1.8, mode the narrow 0."""
    expected = {"argmax": 3.0, "mean": 0.4 * 0.0 + 0.6 * 3.0, "mode": 0.0}
    for rule, value in expected.items():
        actions, chosen = mixture([[0.0], [3.0]], [0.4, 0.6], [[0.1], [2.0]], rule=rule).act(deterministic=True)
        assert actions.shape == (1, 1) and actions.item() == pytest.approx(value, abs=1e-3), rule
        assert chosen.item() == 1  # the acting primitive reported is argmax alpha under every rule
    # mode: the component mean of highest mixture density with n_iterations=0; mean-shift never lowers the density
    dist = mixture([[0.0], [3.0]], [0.4, 0.6], [[0.1], [2.0]])
    assert dist.mixture_mode(n_iterations=0).item() == 0.0
    # one bump between two overlapping equal components: the mode is their midpoint, not a component mean
    dist = mixture([[-0.5, 1.0], [0.5, 1.0]], [0.5, 0.5], [[1.0, 1.0], [1.0, 1.0]])
    th.testing.assert_close(dist.mixture_mode(), th.tensor([[0.0, 1.0]]), atol=1e-3, rtol=0)
    th.testing.assert_close(dist.mixture_mean(), th.tensor([[0.0, 1.0]]))
    means = th.tensor([[[-0.5, 1.0], [0.5, 1.0]]])
    log_density = th.logsumexp(dist.mixture_log_density(th.cat([means, dist.mixture_mode().unsqueeze(1)], 1)), -1)
    assert (log_density[0, -1] >= log_density[0, :2]).all()
    # with selection="argmax" the acting law is one primitive's: every rule is its mean
    for rule in DETERMINISTIC_ACTIONS:
        actions, _ = mixture([[0.0], [3.0]], [0.4, 0.6], [[0.1], [2.0]], "argmax", rule).act(deterministic=True)
        assert actions.item() == 3.0
    # not deterministic: the rule plays no part (a sampled action)
    th.manual_seed(0)
    actions, _ = mixture([[0.0], [3.0]], [0.4, 0.6], [[0.1], [2.0]], rule="mean").act(deterministic=False)
    assert actions.item() != pytest.approx(1.8, abs=1e-3)
    with pytest.raises(ValueError, match="deterministic_action must be one of"):
        PrimitiveMixtureDistribution(spaces.Box(-1, 1, (1,)), "mixture", "median")


@pytest.mark.parametrize("rule", DETERMINISTIC_ACTIONS)
def test_predict_uses_deterministic_action(rule: str, tmp_path):
    """predict(deterministic=True) acts by the rule with z = mu; save / load (model and policy) keeps it."""
    env = IdentityEnvBox(low=-10.0, high=10.0, eps=0.5, ep_length=20)
    policy_kwargs = dict(n_primitives=3, deterministic_action=rule, log_std_init=-1.0)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=32, seed=0, policy_kwargs=policy_kwargs)
    policy = model.policy
    with th.no_grad():  # decoders of different means and stds, alpha far from uniform
        policy.ensemble.log_std.copy_(th.tensor([[-2.0], [0.5], [0.0]]))
        for param in policy.ensemble.parameters():
            param.add_(th.randn_like(param))
    obs = np.linspace(-5, 5, 7, dtype=np.float32).reshape(7, 1)
    with th.no_grad():
        outputs = policy.primitive_forward(th.as_tensor(obs), None, with_values=False)
        mode = policy.distribution_from_outputs(outputs).mixture_mode()
    means, alpha = outputs.action_params, outputs.log_alpha.exp()
    assert (alpha.max(-1).values < 0.99).all(), "the test needs mixtures, not one primitive"
    expected = {
        "argmax": means[th.arange(7), alpha.argmax(-1)],
        "mean": (alpha.unsqueeze(-1) * means).sum(1),
        "mode": mode,
    }[rule]
    actions, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(actions, expected.clamp(-10, 10).numpy(), rtol=1e-5, atol=1e-5)
    if rule != "argmax":  # the rules differ here
        other = InfoBottleneckEnsemblePolicy(env.observation_space, env.action_space, lambda _: 1e-3, **policy_kwargs)
        other.load_state_dict(policy.state_dict())
        other.deterministic_action = "argmax"
        assert not np.allclose(other.predict(obs, deterministic=True)[0], actions)
    _, chosen, _, _ = policy.predict_primitive(obs, deterministic=True)
    np.testing.assert_array_equal(chosen, alpha.argmax(-1).numpy())
    model.save(tmp_path / "model.zip")
    loaded = PPO.load(tmp_path / "model.zip")
    assert loaded.policy.deterministic_action == rule
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], actions, rtol=1e-6, atol=1e-6)
    policy.save(tmp_path / "policy.zip")
    assert InfoBottleneckEnsemblePolicy.load(tmp_path / "policy.zip").deterministic_action == rule


def test_deterministic_action_discrete_and_default(tmp_path):
    """Discrete spaces accept every rule and act by argmax; a model built without the option acts (and loads) argmax."""
    env = IdentityEnv(4, ep_length=20)
    obs = np.arange(4)
    actions = {}
    for rule in DETERMINISTIC_ACTIONS:
        model = A2C("MlpPolicy", env, seed=0, policy_kwargs=dict(deterministic_action=rule))
        actions[rule] = model.predict(obs, deterministic=True)[0]
    for rule in DETERMINISTIC_ACTIONS:
        np.testing.assert_array_equal(actions[rule], actions["argmax"])
    model = A2C("MlpPolicy", IdentityEnvBox(eps=0.5, ep_length=20), seed=0)
    assert model.policy.deterministic_action == "argmax"
    model.save(tmp_path / "default.zip")
    assert "deterministic_action" not in A2C.load(tmp_path / "default.zip").policy_kwargs
    assert A2C.load(tmp_path / "default.zip").policy.deterministic_action == "argmax"
