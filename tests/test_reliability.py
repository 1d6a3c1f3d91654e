"""Reliability (issue 15): no silent NaN, train / eval modes that reach every submodule, bad inputs refused clearly,
2-D Box actions and empty batches as in stock SB3, and a property-style run over random spaces."""

import pickle
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_primitives import (
    A2C,
    MLSHPPO,
    PPO,
    InfoBottleneckEnsemblePolicy,
    OptionCriticPPO,
    RecurrentInfoBottleneckEnsemblePolicy,
    RecurrentPrimitivesA2C,
    RecurrentPrimitivesPPO,
)
from sb3_primitives.analysis.usage import usage_statistics
from sb3_primitives.common.checks import OptionError
from sb3_primitives.mlsh import MLSHPolicy
from sb3_primitives.option_critic import OptionCriticPolicy


class SpaceEnv(gym.Env):
    """Random observations in ``observation_space``; optional NaN / inf injected at one step; episodes of 8 steps."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space, bad_step: int = -1, bad: str = "obs"):
        self.observation_space, self.action_space = observation_space, action_space
        self.bad_step, self.bad, self.t, self.n = bad_step, bad, 0, 0

    def _obs(self):
        obs = self.observation_space.sample()
        if self.n == self.bad_step and self.bad == "obs":
            obs = np.full_like(obs, np.nan)
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.observation_space.seed(seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        if isinstance(self.action_space, spaces.Box):  # (NaN actions are the algorithms' to catch: the shape only)
            assert np.shape(action) == self.action_space.shape, action
        else:
            assert self.action_space.contains(np.asarray(action, dtype=self.action_space.dtype)), action
        self.t += 1
        self.n += 1
        reward = float(np.random.rand())
        if self.n == self.bad_step and self.bad in ("reward", "huge"):
            reward = float(np.inf) if self.bad == "reward" else 1e30  # "huge": finite, but its square overflows
        return self._obs(), reward, False, self.t >= 8, {}


BOX = spaces.Box(-1, 1, (3,), dtype=np.float32)


# --- case 1: one NaN / inf fails fast, in every algorithm --------------------------------------------------------------
ALGOS = [PPO, A2C, RecurrentPrimitivesPPO, RecurrentPrimitivesA2C, OptionCriticPPO, MLSHPPO]
PPO_LIKE = (PPO, RecurrentPrimitivesPPO, OptionCriticPPO, MLSHPPO)


def small_model(algo, env, **kwargs):
    """One of the six algorithms with a 16-step rollout and one epoch over one minibatch."""
    params = dict(n_steps=16, seed=0, **({"batch_size": 16, "n_epochs": 1} if algo in PPO_LIKE else {}))
    if algo is MLSHPPO:
        params.update(macro_duration=4, warmup_time=0, master_batch_size=4)
    return algo("MlpPolicy", env, **params, **kwargs)


def _nan_sample(self, sample_shape=()):
    return th.full(self._extended_shape(th.Size(sample_shape)), float("nan"))


@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
@pytest.mark.parametrize("bad", ["obs", "reward", "action", "loss", "parameters"])
def test_nan_in_env_raises(algo, bad, monkeypatch):
    """A NaN / inf observation, reward, action (sampled), loss term (a finite reward whose square overflows) or
    parameter: the same ``ValueError`` in every algorithm, before the update (the parameters stay finite)."""
    action_space = spaces.Box(-1, 1, (2,), dtype=np.float32) if bad == "action" else spaces.Discrete(3)
    env = SpaceEnv(BOX, action_space, bad_step=5, bad={"loss": "huge"}.get(bad, bad))
    model = small_model(algo, env)
    match = {
        "obs": r"returned a non-finite observation \(NaN / inf\) after a step at rollout step 4, env index \[0\]",
        "reward": r"the environment returned a non-finite reward \[inf\] at rollout step 4, env index \[0\]",
        "action": r"the policy returned a non-finite action \(NaN / inf\) at rollout step 0, env index \[0\]",
        "loss": "non-finite loss terms",
        "parameters": "non-finite",
    }[bad]
    if bad == "action":
        monkeypatch.setattr(th.distributions.Normal, "rsample", _nan_sample)
        monkeypatch.setattr(th.distributions.Normal, "sample", _nan_sample)
        monkeypatch.setattr(th.distributions.Distribution, "_validate_args", False)  # the NaN reaches the action
        if algo is OptionCriticPPO:  # its Gaussian options sample mean + std * randn
            monkeypatch.setattr(th, "randn_like", lambda x, **kwargs: th.full_like(x, float("nan")))
    if bad == "parameters":
        with th.no_grad():
            for parameter in model.policy.parameters():
                parameter.fill_(float("nan"))
    with pytest.raises(ValueError, match=match):
        model.learn(64)
    if bad != "parameters":
        assert all(th.isfinite(p).all() for p in model.policy.parameters())


def test_nan_parameters_and_observation_refused_by_predict():
    model = PPO("MlpPolicy", SpaceEnv(BOX, spaces.Discrete(3)), n_steps=16, batch_size=16)
    with pytest.raises(ValueError, match="non-finite"):
        model.predict(np.full(3, np.nan, dtype=np.float32))
    with th.no_grad():
        model.policy.ensemble.action_net.weight.fill_(np.nan)
    with pytest.raises(ValueError, match="non-finite"):
        model.predict(np.zeros(3, dtype=np.float32), deterministic=True)


def test_usage_statistics_refuse_nan():
    """A NaN alpha is not reported as a collapse onto primitive 0."""
    with pytest.raises(ValueError, match="finite"):
        usage_statistics(np.full((4, 2), np.nan), np.zeros(4, dtype=np.int64), np.zeros((4, 2)))


# --- case 2: train / eval modes reach the stacked extractors ------------------------------------------------------------
class NormDropoutExtractor(BaseFeaturesExtractor):
    def __init__(self, observation_space: spaces.Box, features_dim: int = 8):
        super().__init__(observation_space, features_dim)
        self.net = nn.Sequential(nn.Linear(observation_space.shape[0], 8), nn.BatchNorm1d(8), nn.Dropout(0.5), nn.ReLU())

    def forward(self, x: th.Tensor) -> th.Tensor:
        return self.net(x)


def test_dropout_and_batchnorm_follow_training_mode():
    kwargs = dict(features_extractor_class=NormDropoutExtractor, n_primitives=2)
    model = PPO("MlpPolicy", "Pendulum-v1", n_steps=32, batch_size=16, n_epochs=1, seed=0, policy_kwargs=kwargs)
    extractor = model.policy.features_extractor
    running_mean = extractor.stacked_buffer__net__1__running_mean.clone()
    model.learn(64)  # rollouts with one env in eval mode (BatchNorm needs > 1 value per channel when training)
    assert not th.equal(running_mean, extractor.stacked_buffer__net__1__running_mean)  # updated in train()
    obs = np.array([0.3, -0.2, 0.5], dtype=np.float32)
    actions = {tuple(model.predict(obs, deterministic=True)[0].tolist()) for _ in range(20)}
    assert len(actions) == 1  # Dropout off in evaluation mode: one deterministic action
    model.policy.set_training_mode(True)
    assert extractor.template.training
    model.policy.set_training_mode(False)
    assert not extractor.template.training


# --- case 3: an initial encoder log-std the clamp would freeze ------------------------------------------------------------
@pytest.mark.parametrize("value", [2.5, -10.5, float("nan"), float("inf")])
def test_encoder_log_std_init_outside_clamp_refused(value):
    with pytest.raises(ValueError, match=r"encoder_log_std_init must be a finite number >= -10 and <= 2"):
        PPO("MlpPolicy", "CartPole-v1", policy_kwargs=dict(encoder_log_std_init=value))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(encoder_log_std_max=2.5), r"encoder_log_std_max must be a finite number > -10 and <= 2, got 2.5"),
        (dict(encoder_log_std_max=-10.0), r"encoder_log_std_max must be a finite number > -10 and <= 2"),
        (dict(encoder_log_std_max=float("nan")), r"encoder_log_std_max must be a finite number"),
        (dict(encoder_log_std_init=-1.0, encoder_log_std_max=-2.0), r"encoder_log_std_init must be .* <= -2"),
    ],
)
def test_encoder_log_std_max_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PPO("MlpPolicy", "CartPole-v1", policy_kwargs=kwargs)


# --- case 5: 2-D Box actions and empty batches ------------------------------------------------------------------------------
@pytest.mark.parametrize("algo", [PPO, A2C])
def test_2d_box_actions(algo):
    env = SpaceEnv(BOX, spaces.Box(-1, 1, (2, 3), dtype=np.float32))
    model = algo("MlpPolicy", env, n_steps=16, seed=0, **({"batch_size": 8} if algo is PPO else {}))
    model.learn(32)
    assert model.predict(np.zeros(3, dtype=np.float32))[0].shape == (2, 3)
    assert model.predict(np.zeros((5, 3), dtype=np.float32), deterministic=True)[0].shape == (5, 2, 3)


@pytest.mark.parametrize("action_space", [spaces.Discrete(3), spaces.Box(-1, 1, (2,)), spaces.Box(-1, 1, (2, 2))])
def test_empty_batch(action_space):
    """(MultiDiscrete / MultiBinary go through torch.distributions, which refuses an empty batch, as in stock SB3.)"""
    model = PPO("MlpPolicy", SpaceEnv(BOX, action_space), n_steps=16, batch_size=16)
    actions, _ = model.predict(np.zeros((0, 3), dtype=np.float32))
    assert actions.shape == (0, *action_space.shape)


# --- case 7: one family of option checks ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(share_primitive_trunk="False"), "share_primitive_trunk must be a bool"),
        (dict(decoder_net_arch=[True]), "decoder_net_arch must be a list of integers"),
        (dict(n_primitives=np.float32(2)), "n_primitives must be an integer"),
        (dict(net_arch=dict(pi=[8], qf=[8])), "net_arch"),
    ],
)
def test_policy_options_refused(kwargs, match):
    with pytest.raises(OptionError, match=match):
        PPO("MlpPolicy", "CartPole-v1", policy_kwargs=kwargs)


def test_numpy_scalars_accepted():
    model = PPO(
        "MlpPolicy",
        "CartPole-v1",
        n_steps=16,
        batch_size=16,
        beta_ind=np.float32(0.5),
        reward_split=np.bool_(True),
        policy_kwargs=dict(n_primitives=np.int64(2), temperature=np.float32(0.5), decoder_net_arch=np.array([4])),
    )
    assert model.beta_ind == 0.5 and model.policy.n_primitives == 2 and model.policy.decoder_net_arch == [4]


# --- property-style: random spaces, every algorithm ---------------------------------------------------------------------
ACTION_KINDS = ("Discrete", "MultiDiscrete", "MultiBinary", "Box", "Box2D")
OBS_KINDS = ("Box", "Dict", "Image")


def random_spaces(rng: np.random.Generator, action_kind: str, obs_kind: str) -> tuple[spaces.Space, spaces.Space]:
    """A random observation / action space of the given kinds (random sizes and shapes within each kind)."""
    action = {
        "Discrete": lambda: spaces.Discrete(int(rng.integers(2, 5))),
        "MultiDiscrete": lambda: spaces.MultiDiscrete(rng.integers(2, 4, size=int(rng.integers(1, 3)))),
        "MultiBinary": lambda: spaces.MultiBinary(int(rng.integers(1, 4))),
        "Box": lambda: spaces.Box(-1, 1, (int(rng.integers(1, 4)),), dtype=np.float32),
        "Box2D": lambda: spaces.Box(-1, 1, tuple(int(n) for n in rng.integers(1, 3, size=2)), dtype=np.float32),
    }[action_kind]()
    if obs_kind == "Box":
        obs = spaces.Box(-2, 2, tuple(int(n) for n in rng.integers(1, 4, size=int(rng.integers(1, 3)))), dtype=np.float32)
    elif obs_kind == "Dict":
        obs = spaces.Dict({"a": spaces.Box(-1, 1, (2,), dtype=np.float32), "b": spaces.Discrete(3)})
    else:
        obs = spaces.Box(0, 255, (36, 36, 1), dtype=np.uint8)
    return obs, action


# What each algorithm refuses, and the error: everything else must train, stay finite and reload.
REFUSED = {
    OptionCriticPPO: {
        "MultiDiscrete": "action_space must be a gymnasium Discrete or Box space for Option-Critic, got MultiDiscrete",
        "MultiBinary": "action_space must be a gymnasium Discrete or Box space for Option-Critic, got MultiBinary",
        "Box2D": r"action_space: a Box must be 1-D for Option-Critic, got shape \(",
    },
    MLSHPPO: {"Dict": "MLSHPPO supports Box, Discrete, MultiDiscrete and MultiBinary observations, not Dict"},
}
POLICY_CLASSES = {
    PPO: InfoBottleneckEnsemblePolicy,
    A2C: InfoBottleneckEnsemblePolicy,
    RecurrentPrimitivesPPO: RecurrentInfoBottleneckEnsemblePolicy,
    RecurrentPrimitivesA2C: RecurrentInfoBottleneckEnsemblePolicy,
    OptionCriticPPO: OptionCriticPolicy,
    MLSHPPO: MLSHPolicy,
}

# A process that only loads models and predicts (started once per module: importing torch costs seconds): each
# request is "<algorithm> <model.zip> <steps.pkl> <out.pkl>", each step (obs, state, episode_start) predicted from the
# given state, so a reloaded recurrent / option / sub-policy state is compared step by step.
RELOAD_SCRIPT = """
import pickle, sys, traceback
import sb3_primitives
for line in sys.stdin:
    try:
        name, model_path, steps_path, out_path = line.rstrip("\\n").split("\\t")
        model = getattr(sb3_primitives, name).load(model_path)
        with open(steps_path, "rb") as f:
            steps = pickle.load(f)
        out = [model.predict(x, state=state, episode_start=start, deterministic=True) for x, state, start in steps]
        with open(out_path, "wb") as f:
            pickle.dump(out, f)
        print("ok", flush=True)
    except Exception:
        print(repr(traceback.format_exc()), flush=True)
"""


@pytest.fixture(scope="module")
def reload_predict():
    worker = subprocess.Popen([sys.executable, "-c", RELOAD_SCRIPT], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def run(name: str, model_path, steps: list, tmp_path) -> list:
        with open(tmp_path / "steps.pkl", "wb") as f:
            pickle.dump(steps, f)
        assert worker.stdin is not None and worker.stdout is not None and worker.poll() is None
        worker.stdin.write("\t".join([name, str(model_path), str(tmp_path / "steps.pkl"), str(tmp_path / "out.pkl")]) + "\n")
        worker.stdin.flush()
        answer = worker.stdout.readline().strip()
        assert answer == "ok", f"reload in a fresh process failed: {answer}"
        with open(tmp_path / "out.pkl", "rb") as f:
            return pickle.load(f)

    yield run
    assert worker.stdin is not None
    worker.stdin.close()
    worker.wait(timeout=60)


def _assert_state_equal(a, b) -> None:
    assert (a is None) == (b is None)
    if a is not None:
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def _property_model(algo, seed: int, obs_space: spaces.Space, action_space: spaces.Space, rng: np.random.Generator):
    """The algorithm with the least it needs to train in a few seconds: tiny rollouts and networks."""
    image = obs_space.dtype == np.uint8
    policy = {spaces.Dict: "MultiInputPolicy"}.get(type(obs_space), "CnnPolicy" if image else "MlpPolicy")
    env = SpaceEnv(obs_space, action_space)
    if algo in PPO_LIKE:
        kwargs = dict(n_steps=16, batch_size=8, n_epochs=2)
    else:
        kwargs = dict(n_steps=8)
    if algo is MLSHPPO:  # two rollouts: the master-only warm-up, then the joint update
        policy = "MlpPolicy"  # (its only policy: images are flattened)
        kwargs.update(macro_duration=4, warmup_time=1, train_time=1, master_batch_size=4)
        policy_kwargs = dict(n_subpolicies=int(rng.integers(1, 4)), net_arch=[16], master_net_arch=[16])
    elif algo is OptionCriticPPO:
        option_policy = ["softmax", "epsilon_greedy"][seed % 2]
        policy_kwargs = dict(n_options=int(rng.integers(1, 4)), option_policy=option_policy, net_arch=[16])
    else:
        policy_kwargs = dict(n_primitives=int(rng.integers(1, 4)), selection=["mixture", "sample", "argmax"][seed % 3])
        if algo in (RecurrentPrimitivesPPO, RecurrentPrimitivesA2C):
            policy_kwargs.update(rnn_type=["gru", "lstm"][seed % 2], rnn_hidden_size=8)
    if policy == "CnnPolicy":
        policy_kwargs["features_extractor_kwargs"] = dict(features_dim=16)
    return algo(policy, env, seed=seed, policy_kwargs=policy_kwargs, **kwargs)


@pytest.mark.parametrize("obs_kind", OBS_KINDS)
@pytest.mark.parametrize("action_kind", ACTION_KINDS)
@pytest.mark.parametrize("algo", ALGOS, ids=lambda algo: algo.__name__)
def test_random_spaces_train_finite_and_reload(algo, action_kind, obs_kind, tmp_path, reload_predict):
    """Every algorithm x every kind of action and observation space (random sizes): a space it supports trains with
    finite parameters and predicts the same after a reload in another process (from the same recurrent / option
    states); a space it does not support is refused when the model is built, with an error naming it."""
    seed = 100 * ALGOS.index(algo) + 10 * ACTION_KINDS.index(action_kind) + OBS_KINDS.index(obs_kind)
    rng = np.random.default_rng(seed)
    obs_space, action_space = random_spaces(rng, action_kind, obs_kind)
    refused = REFUSED.get(algo, {})
    match = refused.get(action_kind, refused.get(obs_kind))
    if match is not None:
        with pytest.raises(OptionError, match=match):
            _property_model(algo, seed, obs_space, action_space, rng)
        return
    model = _property_model(algo, seed, obs_space, action_space, rng)
    model.learn(32)
    assert model.num_timesteps == 32
    assert all(th.isfinite(p).all() for p in model.policy.parameters())
    assert isinstance(model.policy, POLICY_CLASSES[algo])
    obs_space.seed(seed)
    batch = [obs_space.sample() for _ in range(4)]
    x = {k: np.stack([b[k] for b in batch]) for k in batch[0]} if isinstance(obs_space, spaces.Dict) else np.stack(batch)
    # a few steps from the start (state None), carrying the state: the recurrent, option and sub-policy states move on
    steps, outputs, state = [], [], None
    for t in range(3):
        start = np.array([t == 0, False, t == 2, False])
        steps.append((x, state, start))
        actions, state = model.predict(x, state=state, episode_start=start, deterministic=True)
        assert actions.shape == (4, *action_space.shape)
        assert all(action_space.contains(np.asarray(a, dtype=action_space.dtype)) for a in actions)
        outputs.append((actions, state))
    single, _ = model.predict(batch[0])
    assert single.shape == action_space.shape
    model.save(tmp_path / "model.zip")
    reloaded = reload_predict(type(model).__name__, tmp_path / "model.zip", steps, tmp_path)
    for (actions, state), (actions_again, state_again) in zip(outputs, reloaded, strict=True):
        np.testing.assert_array_equal(actions_again, actions)
        _assert_state_equal(state_again, state)
