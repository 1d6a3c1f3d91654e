"""Recurrent primitives: the batched cells, states through rollouts and minibatches, the PPO ratio, predict with
state, save / load, checks and a task that needs memory."""

import subprocess
import sys

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO as StockPPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_primitives import PPO
from sb3_primitives.common.checks import OptionError
from sb3_primitives.common.distributions import SELECTION_MODES
from sb3_primitives.envs.memory import CueMemoryEnv
from sb3_primitives.recurrent import (
    BatchedRNNCell,
    RecurrentInfoBottleneckEnsemblePolicy,
    RecurrentPrimitivesA2C,
    RecurrentPrimitivesPPO,
)

SMALL = dict(n_primitives=3, latent_dim=4, net_arch=[16], rnn_hidden_size=8)


def cue_env(n_envs: int = 2, seed: int = 0, delay: int = 2):
    return make_vec_env(CueMemoryEnv, n_envs=n_envs, seed=seed, env_kwargs=dict(delay=delay))


def box_env(n_envs: int = 2, seed: int = 0):
    return make_vec_env(lambda: IdentityEnvBox(eps=0.5, ep_length=5), n_envs=n_envs, seed=seed)


@pytest.mark.parametrize("rnn_type", ["gru", "lstm"])
def test_batched_rnn_cell_matches_torch(rnn_type: str):
    """Each slice computes PyTorch's GRUCell / LSTMCell, the state is zeroed before an episode-starting step, and the
    hand-written backward gives autograd's gradients (inputs, initial states, every weight)."""
    th.manual_seed(0)
    n, s, t, f, h = 2, 3, 5, 4, 6
    cell = BatchedRNNCell(n, f, h, rnn_type).double()
    torch_cells = [(th.nn.GRUCell if rnn_type == "gru" else th.nn.LSTMCell)(f, h).double() for _ in range(n)]
    with th.no_grad():
        for i, tc in enumerate(torch_cells):
            tc.weight_ih.copy_(cell.weight_ih[i].T)
            tc.weight_hh.copy_(cell.weight_hh[i].T)
            tc.bias_ih.copy_(cell.bias_ih[i])
            tc.bias_hh.copy_(cell.bias_hh[i])
    x = th.randn(n, s, t, f, dtype=th.float64, requires_grad=True)
    h0 = th.randn(n, s, h, dtype=th.float64, requires_grad=True)
    c0 = th.randn(n, s, h, dtype=th.float64, requires_grad=True)
    starts = th.zeros(s, t, dtype=th.float64)
    starts[1, 2] = 1.0  # sequence 1 starts an episode at step 2
    out, (h_last, c_last) = cell(x, (h0, c0), starts)
    weights = [th.randn_like(out), th.randn_like(h_last), th.randn_like(c_last)]
    loss = (out * weights[0]).sum() + (h_last * weights[1]).sum() + (c_last * weights[2]).sum()
    grads = th.autograd.grad(loss, [x, h0, c0, cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh])

    reference_loss = th.zeros((), dtype=th.float64)
    outs, lasts, cells = [], [], []
    for i, tc in enumerate(torch_cells):
        hi, ci = h0[i], c0[i]
        steps = []
        for step in range(t):
            keep = (1 - starts[:, step]).unsqueeze(1)
            if rnn_type == "gru":
                hi = tc(x[i, :, step], hi * keep)
            else:
                hi, ci = tc(x[i, :, step], (hi * keep, ci * keep))
            steps.append(hi)
        outs.append(th.stack(steps, 1))
        lasts.append(hi)
        cells.append(ci)
    reference = th.stack(outs), th.stack(lasts), th.stack(cells)
    for value, expected in zip((out, h_last, c_last), reference, strict=True):
        th.testing.assert_close(value, expected, rtol=1e-10, atol=1e-10)
    for weight, value in zip(weights, reference, strict=True):
        reference_loss = reference_loss + (value * weight).sum()
    params = [[getattr(tc, name) for tc in torch_cells] for name in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")]
    flat = [p for group in params for p in group]
    reference_grads = th.autograd.grad(reference_loss, [x, h0, c0, *flat])
    for got, expected in zip(grads[:3], reference_grads[:3], strict=True):
        th.testing.assert_close(got, expected, rtol=1e-8, atol=1e-10)
    for j, got in enumerate(grads[3:]):  # the stacked weights against each cell's (transposed) gradient
        expected = th.stack(reference_grads[3 + n * j : 3 + n * (j + 1)])
        th.testing.assert_close(got, expected.transpose(1, 2) if expected.dim() == 3 else expected, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("selection", SELECTION_MODES)
@pytest.mark.parametrize("env_kind", ["discrete", "box"])
def test_ratio_is_one_at_zero_lr(selection: str, env_kind: str):
    """Stored noise, choice and states: the minibatch's sequences reproduce the rollout's log-probs exactly."""
    env = cue_env() if env_kind == "discrete" else box_env()
    model = RecurrentPrimitivesPPO(
        "MlpPolicy",
        env,
        learning_rate=0.0,
        n_steps=24,
        batch_size=20,  # not a multiple of the episode length: sequences cut by minibatches and padded
        n_epochs=2,
        seed=1,
        policy_kwargs=dict(SMALL, selection=selection),
    )
    model.learn(48)
    assert model.logger.name_to_value["train/clip_fraction"] == 0.0
    assert abs(model.logger.name_to_value["train/approx_kl"]) < 1e-6
    buffer = model.rollout_buffer
    effect = 0.0
    for batch in buffer.get(20):
        actions = batch.actions.long().flatten() if env_kind == "discrete" else batch.actions
        with th.no_grad():
            outputs, dist, log_pi = model.policy.evaluate_primitives(
                batch.observations, actions, batch.noise, batch.chosen, batch.sequence
            )
            log_prob = dist.combine_log_prob(outputs.log_alpha, log_pi, batch.chosen)
            # without the stored states (zeros at every sequence start) the log-probs differ: the states are used
            zeros = tuple(th.zeros_like(x) for x in batch.sequence.states)
            outputs0, _, _ = model.policy.evaluate_primitives(
                batch.observations, actions, batch.noise, batch.chosen, batch.sequence._replace(states=zeros)
            )
        th.testing.assert_close(log_prob, batch.old_log_prob, rtol=0, atol=1e-5)
        th.testing.assert_close(outputs.values, batch.old_values_k, rtol=0, atol=1e-5)
        th.testing.assert_close(outputs.log_alpha.exp(), batch.old_alphas, rtol=0, atol=1e-5)
        effect = max(effect, (outputs0.values - outputs.values).abs().max().item())
    assert effect > 1e-4


def _step_states(policy: RecurrentInfoBottleneckEnsemblePolicy, obs: np.ndarray, states, starts: np.ndarray):
    with th.no_grad():
        step = policy.act(
            th.as_tensor(obs), deterministic=True, states=states, episode_starts=th.as_tensor(starts, dtype=th.float32)
        )
    return step.states


def test_states_reset_at_episode_starts_and_carried():
    """The buffer's state at step t+1 is the cell run on step t's observation from step t's state, reset where an
    episode starts; elsewhere it is carried (not zero)."""
    model = RecurrentPrimitivesA2C("MlpPolicy", cue_env(n_envs=3, delay=2), n_steps=12, seed=0, policy_kwargs=SMALL)
    model.learn(36)
    buffer = model.rollout_buffer
    # after get() the arrays are flattened; read a fresh rollout instead
    model.collect_rollouts(model.env, model._init_callback(None), buffer, 12)  # type: ignore[arg-type]
    h, c = buffer.hidden_states_pi, buffer.cell_states_pi  # (n_steps, n_cells, n_envs, H)
    starts = buffer.episode_starts  # (n_steps, n_envs)
    assert starts[1:].sum() > 0 and (1 - starts[1:]).sum() > 0  # both cases occur in the rollout
    carried = 0
    for t in range(11):
        states = (th.as_tensor(h[t]), th.as_tensor(c[t]))
        expected = _step_states(model.policy, buffer.observations[t], states, starts[t])
        np.testing.assert_allclose(h[t + 1], expected[0].numpy(), rtol=1e-5, atol=1e-6)
        # a zero state instead of the stored one gives another state unless the step starts an episode
        from_zero = _step_states(model.policy, buffer.observations[t], tuple(th.zeros_like(x) for x in states), starts[t])
        same = np.isclose(h[t + 1], from_zero[0].numpy(), atol=1e-6).all(axis=(0, 2))  # per env
        np.testing.assert_array_equal(same[starts[t] == 1], True)
        carried += int((~same[starts[t] == 0]).sum())
    assert carried > 0


def test_predict():
    """sb3-contrib's predict: state None at the start, (h, c) back, episode_start resets, single observations."""
    model = RecurrentPrimitivesPPO("MlpPolicy", cue_env(n_envs=2), n_steps=16, batch_size=16, seed=0, policy_kwargs=SMALL)
    env = model.get_env()
    obs = env.reset()
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (2,) and len(state) == 2
    assert state[0].shape == (3, 2, 8) and state[1].shape == (3, 2, 8)
    _actions2, state2 = model.predict(obs, state=state, episode_start=np.array([True, False]), deterministic=True)
    _, fresh = model.predict(obs, state=None, episode_start=np.array([True, True]), deterministic=True)
    np.testing.assert_allclose(state2[0][:, 0], fresh[0][:, 0], atol=1e-6)  # env 0 was reset: as from zeros
    assert not np.allclose(state2[0][:, 1], fresh[0][:, 1])  # env 1 carried its state
    # one observation (not vectorised)
    single, single_state = model.predict(obs[0], deterministic=True)
    assert np.shape(single) == () and single_state[0].shape == (3, 1, 8)
    # SB3's evaluate_policy passes the state along
    mean, _ = evaluate_policy(model, env, n_eval_episodes=4, deterministic=True)
    assert 0.0 <= mean <= 1.0


def test_save_load(tmp_path):
    """A fresh process gets the same deterministic actions and states from the same observations and states."""
    model = RecurrentPrimitivesPPO("MlpPolicy", box_env(n_envs=1), n_steps=16, batch_size=16, seed=0, policy_kwargs=SMALL)
    model.learn(32)
    path = tmp_path / "model.zip"
    model.save(path)
    rng = np.random.default_rng(0)
    observations = rng.uniform(-1, 1, (6, 1, 1)).astype(np.float32)
    np.save(tmp_path / "obs.npy", observations)
    starts = [True, False, False, True, False, False]

    def run(m):
        state, out = None, []
        for obs, start in zip(observations, starts, strict=True):
            action, state = m.predict(obs, state=state, episode_start=np.array([start]), deterministic=True)
            out.append(np.concatenate([action.ravel(), state[0].ravel()]))
        return np.stack(out)

    expected = run(model)
    code = (
        "import numpy as np, sys\n"
        "from sb3_primitives.recurrent import RecurrentPrimitivesPPO\n"
        f"m = RecurrentPrimitivesPPO.load({str(path)!r})\n"
        f"obs = np.load({str(tmp_path / 'obs.npy')!r}); starts = {starts!r}; state = None; out = []\n"
        "for o, s in zip(obs, starts):\n"
        "    a, state = m.predict(o, state=state, episode_start=np.array([s]), deterministic=True)\n"
        "    out.append(np.concatenate([a.ravel(), state[0].ravel()]))\n"
        f"np.save({str(tmp_path / 'out.npy')!r}, np.stack(out))\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    np.testing.assert_array_equal(np.load(tmp_path / "out.npy"), expected)
    loaded = RecurrentPrimitivesPPO.load(path, env=box_env(n_envs=1))
    assert loaded.policy.rnn_hidden_size == 8 and loaded.policy.n_primitives == 3
    loaded.learn(16)  # training resumes after load (states re-initialised)


@pytest.mark.parametrize(
    "layout",
    [
        dict(share_features_extractor=False),  # 2K cells: the value path has its own
        dict(share_primitive_trunk=True),  # one extractor and one cell for all primitives
        dict(value_input="features_and_latent", rnn_type="lstm"),  # the paper's value input, LSTM cells
        dict(gating="learned"),
    ],
)
def test_layouts(layout: dict):
    model = RecurrentPrimitivesPPO(
        "MlpPolicy",
        cue_env(),
        learning_rate=0.0,
        n_steps=16,
        batch_size=12,
        n_epochs=1,
        seed=0,
        policy_kwargs=dict(SMALL, **layout),
    )
    model.learn(32)
    assert abs(model.logger.name_to_value["train/approx_kl"]) < 1e-6
    n_cells = model.policy.state_shape[0]
    assert n_cells == {"share_features_extractor": 6, "share_primitive_trunk": 1}.get(next(iter(layout)), 3)
    axes = model.policy.primitive_axes()
    memory_axis = axes["ensemble.memory.weight_ih"]
    assert (memory_axis is None) == bool(layout.get("share_primitive_trunk"))


def test_minigrid_extractor():
    """The paper's MiniGrid primitive: CNN -> cell on the image features, the mission encoding beside it."""
    from sb3_primitives.envs import MiniGridFeaturesExtractor

    env = make_vec_env("Primitives-Pickup-v0", n_envs=2, seed=0)
    model = RecurrentPrimitivesA2C(
        "MultiInputPolicy",
        env,
        n_steps=5,
        seed=0,
        policy_kwargs=dict(
            n_primitives=2,
            latent_dim=8,
            net_arch=[],
            rnn_hidden_size=16,
            value_input="features_and_latent",
            features_extractor_class=MiniGridFeaturesExtractor,
            features_extractor_kwargs=dict(embedding_dim=8, gru_hidden=8),
        ),
    )
    ensemble = model.policy.ensemble
    assert ensemble.memory.input_size == ensemble.features_dim - 8  # the mission's 8 bypass the cell
    assert ensemble.pi_net.in_features if hasattr(ensemble.pi_net, "in_features") else True
    model.learn(20)
    obs = env.reset()
    actions, state = model.predict(obs)
    assert actions.shape == (2,) and state[0].shape == (2, 2, 16)


@pytest.mark.parametrize("algo", [RecurrentPrimitivesPPO, RecurrentPrimitivesA2C])
def test_deterministic_action(algo, tmp_path):
    """The recurrent policies take deterministic_action: "mean" acts sum_k alpha_k mu_k from the state, and is saved."""
    kwargs = dict(n_steps=16, batch_size=16) if algo is RecurrentPrimitivesPPO else dict(n_steps=8)
    model = algo("MlpPolicy", box_env(n_envs=2), seed=0, policy_kwargs={**SMALL, "deterministic_action": "mean"}, **kwargs)
    model.learn(32)
    policy = model.policy
    obs = np.array([[0.3], [-0.6]], dtype=np.float32)
    state = (np.random.default_rng(0).normal(size=(3, 2, 8)).astype(np.float32),) * 2
    actions, _ = model.predict(obs, state=state, deterministic=True)
    with th.no_grad():
        states = (th.as_tensor(state[0]), th.as_tensor(state[1]))
        outputs = policy.primitive_forward(th.as_tensor(obs), None, False, states, th.zeros(2))
    expected = (outputs.log_alpha.exp().unsqueeze(-1) * outputs.action_params).sum(1).clamp(-1, 1)
    np.testing.assert_allclose(actions, expected.numpy(), rtol=1e-5, atol=1e-6)
    with pytest.raises(OptionError, match="deterministic_action"):
        algo("MlpPolicy", box_env(), policy_kwargs={**SMALL, "deterministic_action": "first"})
    model.save(tmp_path / "model.zip")
    loaded = algo.load(tmp_path / "model.zip")
    assert loaded.policy.deterministic_action == "mean"
    np.testing.assert_allclose(loaded.predict(obs, state=state, deterministic=True)[0], actions, rtol=1e-6, atol=1e-6)


def test_bad_arguments():
    with pytest.raises(OptionError, match="rnn_type"):
        RecurrentPrimitivesPPO("MlpPolicy", cue_env(), policy_kwargs=dict(rnn_type="rnn"))
    with pytest.raises(OptionError, match="rnn_hidden_size"):
        RecurrentPrimitivesPPO("MlpPolicy", cue_env(), policy_kwargs=dict(rnn_hidden_size=0))
    with pytest.raises(OptionError, match="value_input"):
        RecurrentPrimitivesPPO("MlpPolicy", cue_env(), policy_kwargs=dict(value_input="latent"))
    from sb3_primitives import InfoBottleneckEnsemblePolicy

    with pytest.raises(TypeError, match="feed-forward"):
        RecurrentPrimitivesPPO(InfoBottleneckEnsemblePolicy, cue_env())
    with pytest.raises(TypeError, match="RecurrentPrimitivesPPO"):
        PPO(RecurrentInfoBottleneckEnsemblePolicy, cue_env())
    model = RecurrentPrimitivesPPO("MlpPolicy", cue_env(), n_steps=8, batch_size=8, policy_kwargs=SMALL)
    obs = model.get_env().reset()
    with pytest.raises(ValueError, match="state arrays must have shape"):
        model.predict(obs, state=(np.zeros((3, 1, 8)), np.zeros((3, 1, 8))))
    with pytest.raises(ValueError, match="episode_start must have one entry per env"):
        model.predict(obs, episode_start=np.array([True]))
    with pytest.raises(TypeError, match="needs the recurrent states"):
        model.policy.predict_values(th.as_tensor(obs))
    with pytest.raises(TypeError, match="needs the recurrent states"):
        StockPPO(RecurrentInfoBottleneckEnsemblePolicy, cue_env(), n_steps=8, batch_size=8).learn(8)
    assert isinstance(model.action_space, spaces.Discrete)


def test_memory_task_learning():
    """On a task that needs memory the recurrent ensemble learns it, the feed-forward ensemble and flat PPO cannot
    (at most 1/2 on 2 cues), and it reaches what sb3-contrib's RecurrentPPO reaches at the same budget."""
    kwargs = dict(n_steps=32, batch_size=64, n_epochs=4, learning_rate=1e-3, seed=0)
    steps, net = 10_000, dict(net_arch=[32])

    def score(model) -> float:
        model.learn(steps)
        return evaluate_policy(model, cue_env(n_envs=8, seed=100, delay=4), n_eval_episodes=100)[0]

    recurrent = score(
        RecurrentPrimitivesPPO(
            "MlpPolicy", cue_env(8, delay=4), policy_kwargs=dict(n_primitives=4, rnn_hidden_size=32, **net), **kwargs
        )
    )
    contrib = score(
        RecurrentPPO("MlpLstmPolicy", cue_env(8, delay=4), policy_kwargs=dict(lstm_hidden_size=32, **net), **kwargs)
    )
    feed_forward = score(PPO("MlpPolicy", cue_env(8, delay=4), policy_kwargs=dict(n_primitives=4, **net), **kwargs))
    flat = score(StockPPO("MlpPolicy", cue_env(8, delay=4), policy_kwargs=net, **kwargs))
    assert recurrent >= 0.9, (recurrent, contrib, feed_forward, flat)
    assert recurrent >= contrib - 0.1
    assert feed_forward <= 0.7 and flat <= 0.7


def _deterministic_rollout(model, obs: np.ndarray, n_steps: int = 3) -> np.ndarray:
    """Actions of ``n_steps`` deterministic steps from zero states, the same observation each step."""
    policy, out = model.policy, []
    states = policy.initial_state(obs.shape[0])
    for t in range(n_steps):
        with th.no_grad():
            step = policy.act(th.as_tensor(obs), True, states=states, episode_starts=th.full((obs.shape[0],), float(t == 0)))
        states = step.states
        out.append(step.actions.numpy())
    return np.array(out)


def test_transfer():
    """Copy, combine, remove, add and freeze work on the recurrent cells like on every declared primitive tensor."""
    from sb3_primitives.tools.transfer import add_primitives, combine, freeze_primitives, remove_primitives, transfer_to_env

    env = cue_env()
    model = RecurrentPrimitivesA2C("MlpPolicy", env, n_steps=8, seed=0, policy_kwargs=dict(SMALL, n_primitives=2))
    model.learn(64)
    obs = env.reset()
    expected = _deterministic_rollout(model, obs)
    combined = combine(model, model)
    assert combined.policy.n_primitives == 4 and isinstance(combined, RecurrentPrimitivesA2C)
    np.testing.assert_array_equal(_deterministic_rollout(combined, obs), expected)
    np.testing.assert_array_equal(_deterministic_rollout(remove_primitives(combined, [2, 3]), obs), expected)
    np.testing.assert_array_equal(_deterministic_rollout(transfer_to_env(model, env), obs), expected)
    assert add_primitives(model, 1).policy.state_shape == (3, 8)
    frozen = freeze_primitives(transfer_to_env(model, env), [0])
    before = frozen.policy.ensemble.memory.weight_ih.detach().clone()
    frozen.learn(64)
    after = frozen.policy.ensemble.memory.weight_ih.detach()
    assert th.equal(before[0], after[0]) and not th.equal(before[1], after[1])


def test_usage():
    """Usage evaluation carries the states; the usage statistics are logged like the feed-forward ones."""
    from sb3_primitives.analysis.usage import evaluate_usage

    model = RecurrentPrimitivesPPO("MlpPolicy", cue_env(), n_steps=16, batch_size=16, seed=0, policy_kwargs=SMALL)
    model.learn(32)
    assert "primitives/usage_0" in model.logger.name_to_value
    evaluation = evaluate_usage(model, cue_env(seed=3), n_episodes=4, deterministic=False)
    assert len(evaluation.episode_returns) == 4


def test_evaluate_success_video_and_continual(tmp_path):
    """Success evaluation, videos and the continual runner carry the states of a recurrent model."""
    import gymnasium as gym

    from sb3_primitives.analysis.evaluation import evaluate_success
    from sb3_primitives.analysis.video import record_rollout
    from sb3_primitives.tools.continual import Stage, run_continual

    env_id = "Primitives-FourRooms2Goals-v0"
    model = RecurrentPrimitivesPPO(
        "MlpPolicy", make_vec_env(env_id, n_envs=2, seed=0), n_steps=32, batch_size=32, n_epochs=1, seed=0, policy_kwargs=SMALL
    )
    result = evaluate_success(model, make_vec_env(env_id, n_envs=2, seed=1), n_episodes=4)
    assert result.n_episodes == 4 and len(result.usage) == 3
    recording = record_rollout(
        model, gym.make(env_id, render_mode="rgb_array", max_steps=10), str(tmp_path / "run.gif"), n_episodes=2, seed=0
    )
    assert len(recording.chosen) == 20  # two episodes of 10 steps, one frame each
    continual = run_continual(
        model, [Stage(env_id, 1.0, 64), Stage("Primitives-FourRooms4Goals-v0", 1.0, 64)], eval_freq=64, n_eval_episodes=2
    )
    assert [stage.frames for stage in continual.stages] == [64, 64]
    assert all(len(stage.usage) == 3 for stage in continual.stages)


def test_cli_train_eval_plot(tmp_path):
    """The zoo path (registry entry and yaml) trains a recurrent model; eval and plot read its run folder."""
    from tests.test_cli import last_json, run_cli, run_folder

    env_id = "Primitives-FourRoomsOpposite-v0"
    train = run_cli(
        "train", "--algo", "recurrent_primitives_ppo", "--env", env_id, "--seed", "0", "--timesteps", "256",
        "--log-dir", str(tmp_path), "--eval-freq", "128", "--eval-episodes", "2", "--n-envs", "2", "--num-threads", "1",
        "n_steps=64", "batch_size=64", "n_epochs=1", "policy_kwargs=dict(n_primitives=2, rnn_hidden_size=8)",
    )  # fmt: skip
    assert train.returncode == 0, train.stderr[-3000:]
    run = run_folder(tmp_path, "recurrent_primitives_ppo", env_id)
    model = RecurrentPrimitivesPPO.load(run / f"{env_id}.zip", device="cpu")
    assert model.policy.rnn_hidden_size == 8 and model.policy.net_arch == [64]  # the yaml's net_arch kept
    evaluation = run_cli("eval", "--env", env_id, "--model", str(run), "--episodes", "2", "--n-envs", "2", "--json")
    assert evaluation.returncode == 0, evaluation.stderr[-3000:]
    assert set(last_json(evaluation.stdout)["modes"]) == {"stochastic", "deterministic"}
    plot = run_cli("plot", str(run), "--out", str(tmp_path / "figures"))
    assert plot.returncode == 0, plot.stderr[-3000:]
    assert list((tmp_path / "figures").glob("*.png"))
