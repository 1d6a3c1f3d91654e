"""Environments of the paper: registration, checkers, dynamics (Four-rooms, bandits, MiniGrid) and the extractor."""

from __future__ import annotations

import copy
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.preprocessing import is_image_space, preprocess_obs
from torch.func import functional_call, stack_module_state, vmap

import sb3_primitives.envs as E
from sb3_primitives.common.ensemble import StackedExtractor
from sb3_primitives.envs import (
    FOUR_ROOMS_GOAL_SETS,
    FOUR_ROOMS_GOALS,
    MISSION_VOCAB,
    ChannelsFirstImageWrapper,
    FourRoomsEnv,
    LinearGRU,
    MiniGridFeaturesExtractor,
    MissionTokenWrapper,
    MovingBanditsEnv,
    PickupEnv,
    UnlockEnv,
    UnlockPickupEnv,
    make_minigrid_env,
)

NON_ANT_IDS = [i for i in E.ENV_IDS if i not in E.ANT_IDS]


def _make(env_id: str, **kwargs) -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the current ids make without any warning (no "out of date", no deprecation)
        warnings.filterwarnings("ignore", module="minigrid")  # minigrid's own notices
        return gym.make(env_id, **kwargs)


# ---------------------------------------------------------------- registration, checkers, seeding


def test_import_is_light_and_works_without_robotics():
    code = (
        "import sys; sys.modules['gymnasium_robotics'] = sys.modules['mujoco'] = None\n"  # as if not installed
        "import gymnasium as gym, sb3_primitives.envs as E\n"
        "print(any(m in sys.modules for m in ('minigrid', 'pygame')))\n"
        "gym.make('Primitives-FourRooms8Goals-v0').reset(seed=0)\n"
        "try:\n    gym.make('Primitives-AntCross3-v0')\nexcept ImportError:\n    print('lazy')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "lazy"]


def test_all_ids_registered():
    assert len(E.ENV_IDS) == 11
    for env_id in E.ENV_IDS:
        assert env_id in gym.registry
    E.register_envs()  # idempotent


@pytest.mark.parametrize("env_id", NON_ANT_IDS)
def test_checkers(env_id):
    env = _make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 warns that a 3-D float Box "seems" to be an image (it is not, on purpose)
        # minigrid's "human" mode needs a display: its rgb_array render is tested below
        gym_check_env(env.unwrapped, skip_render_check=env_id in E.MINIGRID_IDS)
        sb3_check_env(_make(env_id))


@pytest.mark.parametrize("env_id", NON_ANT_IDS)
def test_seeded_reset_and_rollout_reproducible(env_id):
    def rollout(seed: int) -> list:
        env = _make(env_id)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for _ in range(30):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace.append((obs, reward, terminated, truncated))
            if terminated or truncated:
                trace.append(env.reset()[0])
        return trace

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert repr(a) == repr(b)
    assert repr(a) != repr(c)


@pytest.mark.parametrize("env_id", ["Primitives-FourRooms2Goals-v0", "Primitives-MovingBandits-v0", "Primitives-Pickup-v0"])
def test_rgb_array_render(env_id):
    env = _make(env_id, render_mode="rgb_array")  # SB3's make_vec_env asks for rgb_array
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize(
    ("factory", "kwargs", "error", "match"),
    [
        (FourRoomsEnv, {"num_goals": 3}, ValueError, "num_goals"),
        (FourRoomsEnv, {"goals": ((0, 0),)}, ValueError, "goals"),
        (FourRoomsEnv, {"goals": ((1, 1), (1, 1))}, ValueError, "distinct"),
        (FourRoomsEnv, {"max_steps": 0}, ValueError, "max_steps"),
        (FourRoomsEnv, {"success_prob": 1.5}, ValueError, "success_prob"),
        (FourRoomsEnv, {"render_mode": "human"}, ValueError, "render_mode"),
        (MovingBanditsEnv, {"max_steps": 2.5}, ValueError, "max_steps"),
        (MovingBanditsEnv, {"goal_radius": -1}, ValueError, "goal_radius"),
        (MovingBanditsEnv, {"step_size": "big"}, ValueError, "step_size"),
        (MovingBanditsEnv, {"num_points": 0}, ValueError, "num_points"),
        (PickupEnv, {"view_size": 4}, ValueError, "view_size"),
        (PickupEnv, {"obj_types": ("key", "door")}, ValueError, "obj_types"),
        (PickupEnv, {"num_objs": 0}, ValueError, "num_objs"),
        (UnlockEnv, {"max_steps": -5}, ValueError, "max_steps"),
        (UnlockPickupEnv, {"decay_reward": "yes"}, TypeError, "decay_reward"),
        (make_minigrid_env, {"task": "fetch"}, ValueError, "task"),
        (make_minigrid_env, {"task": 3}, TypeError, "task"),
        (make_minigrid_env, {"task": "unlock", "max_mission_len": 0}, ValueError, "max_len"),
    ],
)
def test_invalid_arguments(factory, kwargs, error, match):
    with pytest.raises(error, match=match):
        factory(**kwargs)


# ---------------------------------------------------------------- Four-rooms


def test_fourrooms_layout_and_goal_sets():
    env = FourRoomsEnv()
    assert env.n_states == 104 and env.observation_space.shape == (104,)
    assert env._walls.shape == (13, 13) and (~env._walls[1:-1, 1:-1]).sum() == 104
    for small, big in ((2, 4), (4, 8)):
        assert set(FOUR_ROOMS_GOALS[small]) < set(FOUR_ROOMS_GOALS[big])
    for env_id, goals in zip(E.FOUR_ROOMS_IDS, (*(FOUR_ROOMS_GOALS[n] for n in (2, 4, 8)), ((1, 1), (11, 11))), strict=True):
        env = _make(env_id).unwrapped
        seen, starts = set(), set()
        for seed in range(600):
            obs, info = env.reset(seed=seed)
            assert obs.sum() == 1 and obs.dtype == np.float32
            assert env.state != env.goal_state
            seen.add(info["goal"])
            starts.add(env.state)
        assert seen == set(goals)
        assert len(starts) >= 100  # uniform start over the free cells (expected ~103.8 distinct of 104)


def test_fourrooms_deprecated_ids_are_aliases():
    """The old ids make the same task as the new ones (one release), with a warning naming the new id."""
    for old_id, new_id in E.DEPRECATED_IDS.items():
        with pytest.warns(FutureWarning, match=f"use {new_id!r}"), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*is out of date.*")
            old = gym.make(old_id).unwrapped
        assert old.goals == _make(new_id).unwrapped.goals


def test_fourrooms_opposite_goals_need_memory():
    """Opposite rooms: the best memoryless plan (go to one goal) succeeds about half the time within 300 steps."""
    env = _make("Primitives-FourRoomsOpposite-v0").unwrapped
    assert env.goals == ((1, 1), (11, 11)) and FOUR_ROOMS_GOAL_SETS["opposite"] == env.goals
    rooms = {(r > 6, c > 6) for r, c in env.goals}
    assert rooms == {(False, False), (True, True)}  # top-left and bottom-right rooms
    with pytest.raises(ValueError, match="goal_set"):
        FourRoomsEnv(goal_set="nearby")


def test_fourrooms_walls_block():
    env = FourRoomsEnv(success_prob=1.0)
    env.reset(seed=0)
    env.state = env.cell_to_state[(1, 1)]  # top-left corner
    env.goal_state = env.cell_to_state[(11, 11)]
    for action in (0, 2):  # up, left: walls
        obs, *_ = env.step(action)
        assert env.state == env.cell_to_state[(1, 1)] and obs[env.state] == 1
    env.step(3)
    assert env.cells[env.state] == (1, 2)
    env.step(1)
    assert env.cells[env.state] == (2, 2)


def test_fourrooms_slip_frequencies():
    env = FourRoomsEnv()
    env.reset(seed=123)
    centre = env.cell_to_state[(3, 3)]  # all four neighbours free
    env.goal_state = env.cell_to_state[(11, 11)]
    moved = {(2, 3): 0, (4, 3): 0, (3, 2): 0, (3, 4): 0}  # up, down, left, right
    n = 30_000
    for _ in range(n):
        env.state, env.step_count = centre, 0
        env.step(0)  # always "up"
        moved[env.cells[env.state]] += 1
    freqs = np.array(list(moved.values())) / n
    # executed w.p. 2/3, each other action 1/9 (std ~0.003 and ~0.002 at n=30k)
    np.testing.assert_allclose(freqs, [2 / 3, 1 / 9, 1 / 9, 1 / 9], atol=0.015)


def test_fourrooms_reward_termination_timeout():
    env = FourRoomsEnv(success_prob=1.0, max_steps=300)
    env.reset(seed=0)
    env.goal_state = env.cell_to_state[(1, 2)]
    env.state = env.cell_to_state[(1, 1)]
    _, reward, terminated, truncated, info = env.step(3)
    assert (reward, terminated, truncated, info["is_success"]) == (1.0, True, False, True)

    env = _make("Primitives-FourRooms2Goals-v0")
    env.reset(seed=1)
    env.unwrapped.goal_state = env.unwrapped.cell_to_state[(11, 11)]
    env.unwrapped.state = env.unwrapped.cell_to_state[(1, 1)]
    env.unwrapped.success_prob = 1.0
    for t in range(300):
        _, reward, terminated, truncated, info = env.step(0)  # bump into the top wall forever
        assert reward == 0 and not terminated
        assert truncated == (t == 299)
    assert info["is_success"] is False


# ---------------------------------------------------------------- moving bandits


def test_bandits_reward_and_success():
    env = MovingBanditsEnv()
    seed = 0
    while True:  # a seed whose two points are far apart
        obs, info = env.reset(seed=seed)
        if np.linalg.norm(env.points[0] - env.points[1]) > 120:
            break
        seed += 1
    assert obs.shape == (6,) and np.allclose(obs[:2], 0.5) and info["correct_point"] == env.correct
    np.testing.assert_allclose(obs[2:] * 400, env.points.ravel(), rtol=1e-6)
    correct, wrong = env.points[env.correct], env.points[1 - env.correct]
    # stand 40 away from the correct point (then "stay"): reward 1
    env.pos = correct + np.array([40.0, 0.0])
    assert env.step(0)[1] == 1.0
    env.pos = correct + np.array([0.0, 50.0])  # radius is strict (MLSH: d^2 < 2500)
    assert env.step(0)[1] == 0.0
    env.pos = wrong.copy()
    assert env.step(0)[1] == 0.0
    env.pos = np.array([200.0, 200.0])
    x0 = env.pos[0]
    env.step(1)
    assert env.pos[0] == x0 + 20  # MLSH step size
    env.pos = np.array([340.0, 30.0])
    env.step(1)
    env.step(4)
    np.testing.assert_allclose(env.pos, [350.0, 27.0])  # MLSH clip [27, 350]

    env.reset(seed=0)
    total, info = 0.0, {}
    for t in range(50):
        _, reward, terminated, truncated, info = env.step(0)
        total += reward
        assert not terminated and truncated == (t == 49)
    assert info["is_success"] == (total > 0)


def test_bandits_oracle_succeeds():
    env = MovingBanditsEnv()
    successes = []
    for seed in range(20):
        env.reset(seed=seed)
        target = env.points[env.correct]
        total = 0.0
        for _ in range(50):
            dx, dy = target - env.pos
            action = (1 if dx > 0 else 2) if abs(dx) >= max(abs(dy), 10) else ((3 if dy > 0 else 4) if abs(dy) >= 10 else 0)
            _, reward, *_, info = env.step(action)
            total += reward
        successes.append(info["is_success"])
        assert total >= 30  # 200*sqrt(2)/20 ~ 14 steps at most to arrive, then 1 per step
    assert all(successes)


# ---------------------------------------------------------------- MiniGrid


def test_minigrid_observation_layout():
    for env_id in E.MINIGRID_IDS:
        env = _make(env_id)
        obs, _ = env.reset(seed=0)
        assert obs["image"].shape == (3, 5, 5) and obs["image"].dtype == np.float32  # view 5 by default
        assert obs["mission"].shape == (10,) and obs["mission"].dtype == np.int64
        assert env.observation_space["direction"] == gym.spaces.Discrete(4)
        assert env.unwrapped.max_steps == 500
        # raw minigrid codes, channels first
        raw = env.unwrapped.gen_obs()["image"]
        np.testing.assert_array_equal(obs["image"], raw.transpose(2, 0, 1))
        assert not is_image_space(env.observation_space["image"])  # so SB3 neither transposes nor divides by 255
        batch = {k: th.as_tensor(v[None]) for k, v in obs.items()}
        pre = preprocess_obs(batch, env.observation_space)
        th.testing.assert_close(pre["image"][0], th.as_tensor(obs["image"]))
        assert pre["direction"].shape == (1, 4)  # SB3 one-hots the heading
        th.testing.assert_close(pre["mission"][0].long(), th.as_tensor(obs["mission"]))  # ids survive as floats
    env = _make("Primitives-Unlock-v0", view_size=7, max_steps=100)
    assert env.reset(seed=0)[0]["image"].shape == (3, 7, 7) and env.unwrapped.max_steps == 100


def test_pickup_generates_boxes_and_missions():
    env = _make("Primitives-Pickup-v0").unwrapped
    targets, missions = set(), set()
    for seed in range(100):
        env.reset(seed=seed)
        targets.add(env.targetType)
        missions.add(env.mission.rsplit(" ", 2)[0])
        assert env.width == 8 and len([o for o in env.grid.grid if o is not None and o.type != "wall"]) == 3
    assert targets == {"key", "ball", "box"}
    assert missions == {"get a", "go get a", "fetch a", "go fetch a", "you must fetch a"}


def test_mission_tokens_shared_vocabulary():
    assert MISSION_VOCAB[0] == "<pad>" and len(set(MISSION_VOCAB)) == len(MISSION_VOCAB)
    encoded = {}
    for env_id in E.MINIGRID_IDS:
        env = _make(env_id)
        wrapper = env.get_wrapper_attr("encode").__self__
        assert wrapper.vocabulary == MISSION_VOCAB
        assert env.observation_space["mission"].high.max() == len(MISSION_VOCAB) - 1
        for seed in range(30):
            obs, _ = env.reset(seed=seed)
            mission = env.unwrapped.mission
            words = mission.split()
            ids = obs["mission"]
            np.testing.assert_array_equal(ids[: len(words)], [MISSION_VOCAB.index(w) for w in words])
            assert (ids[len(words) :] == 0).all() and (ids[: len(words)] > 0).all()
            assert wrapper.decode(ids) == mission
            for word, i in zip(words, ids, strict=False):
                assert encoded.setdefault(word, i) == i  # same word, same id, across tasks
    assert {"the", "box", "pick", "open", "fetch"} <= set(encoded)
    wrapper = MissionTokenWrapper(UnlockEnv(), max_len=4)
    with pytest.raises(ValueError, match="'unicorn'"):
        wrapper.encode("pick up the unicorn")
    with pytest.raises(ValueError, match="max_len"):
        wrapper.encode("open the door and pick up the box")
    np.testing.assert_array_equal(wrapper.encode("Open the door."), wrapper.encode("open the door"))  # case, punctuation
    with pytest.raises(TypeError, match="Dict"):
        MissionTokenWrapper(FourRoomsEnv())
    with pytest.raises(ValueError, match="vocabulary"):
        MissionTokenWrapper(UnlockEnv(), vocabulary=("open", "the"))


def test_minigrid_paper_reward_and_success():
    for decay, expected in ((False, 1.0), (True, 1 - 0.9 * 1 / 500)):
        env = make_minigrid_env("pickup", decay_reward=decay)
        env.reset(seed=5)
        base = env.unwrapped
        target = next(o for o in base.grid.grid if o is not None and (o.type, o.color) == (base.targetType, base.targetColor))
        base.grid.set(*target.cur_pos, None)
        base.grid.set(*base.front_pos, target)
        _, reward, terminated, truncated, info = env.step(base.actions.pickup)
        assert terminated and not truncated and info["is_success"]
        assert reward == pytest.approx(expected)
    env = make_minigrid_env("unlockpickup")
    env.reset(seed=0)
    for t in range(500):
        _, reward, terminated, truncated, info = env.step(env.unwrapped.actions.left)
        assert not terminated and truncated == (t == 499)
    assert info["is_success"] is False and reward == 0


def test_unlock_success_scripted():
    env = make_minigrid_env("unlock")
    env.reset(seed=2)
    base = env.unwrapped
    key = next(o for o in base.grid.grid if o is not None and o.type == "key")
    base.carrying, key.cur_pos = key, np.array([-1, -1])
    base.agent_pos = (base.door.cur_pos[0] - 1, base.door.cur_pos[1])
    base.agent_dir = 0  # facing the door (right)
    _, reward, terminated, _, info = env.step(base.actions.toggle)
    assert base.door.is_open and terminated and reward == 1.0 and info["is_success"]


# ---------------------------------------------------------------- features extractor


def _minigrid_batch(env_id: str = "Primitives-UnlockPickup-v0", n: int = 6):
    env = _make(env_id)
    obs = [env.reset(seed=s)[0] for s in range(n)]
    batch = {k: th.as_tensor(np.stack([o[k] for o in obs])) for k in env.observation_space.spaces}
    return env.observation_space, preprocess_obs(batch, env.observation_space)


def test_linear_gru_matches_torch_gru_and_ignores_padding():
    th.manual_seed(0)
    gru, ref = LinearGRU(8, 16), th.nn.GRU(8, 16, batch_first=True)
    with th.no_grad():
        ref.weight_ih_l0.copy_(gru.input_to_hidden.weight)
        ref.bias_ih_l0.copy_(gru.input_to_hidden.bias)
        ref.weight_hh_l0.copy_(gru.hidden_to_hidden.weight)
        ref.bias_hh_l0.copy_(gru.hidden_to_hidden.bias)
    x = th.randn(4, 6, 8)
    th.testing.assert_close(gru(x, th.ones(4, 6, dtype=th.bool)), ref(x)[1][0])
    mask = th.tensor([[True] * 3 + [False] * 3] * 4)
    th.testing.assert_close(gru(x, mask), ref(x[:, :3])[1][0])  # padded steps keep the state


def test_extractor_shapes_padding_and_direction():
    space, pre = _minigrid_batch()
    th.manual_seed(0)
    ext = MiniGridFeaturesExtractor(space)
    out = ext(pre)
    assert out.shape == (6, ext.features_dim) and ext.features_dim == 32 * 2 * 2 + 4 + 128
    # more padding, same encoding
    longer = {**pre, "mission": th.cat([pre["mission"], th.zeros(6, 5)], dim=1)}
    th.testing.assert_close(ext(longer), out)
    # a raw heading index gives the same features as SB3's one-hot
    for direction in (pre["direction"].argmax(dim=1), pre["direction"].argmax(dim=1, keepdim=True), pre["direction"][:, None]):
        th.testing.assert_close(ext({**pre, "direction": direction}), out)  # (B,), (B, 1), and SB3-buffer (B, 1, 4)
    # the mission matters (different missions, different features)
    other = {**pre, "mission": pre["mission"].roll(1, dims=0)}
    assert not th.allclose(ext(other), out)
    out.sum().backward()
    assert ext.embedding.weight.grad is not None and ext.gru.hidden_to_hidden.weight.grad.abs().sum() > 0
    assert MiniGridFeaturesExtractor(_make("Primitives-Pickup-v0", view_size=7).observation_space).features_dim == 512 + 132
    with pytest.raises(ValueError, match="image"):
        MiniGridFeaturesExtractor(PickupEnv().observation_space)  # raw minigrid: (V, V, 3) uint8 and a text mission


def test_extractor_vmap_over_stacked_copies():
    space, pre = _minigrid_batch()
    th.manual_seed(1)
    copies = [MiniGridFeaturesExtractor(space) for _ in range(3)]
    params, buffers = stack_module_state(copies)
    base = copy.deepcopy(copies[0]).to("meta")

    def call(p, b, x):
        return functional_call(base, (p, b), (x,))

    expected = th.stack([m(pre) for m in copies])
    th.testing.assert_close(vmap(call, in_dims=(0, 0, None))(params, buffers, pre), expected)
    # per-copy inputs too
    per_copy = {k: v.unsqueeze(0).expand(3, *v.shape).clone() for k, v in pre.items()}
    th.testing.assert_close(vmap(call, in_dims=(0, 0, 0))(params, buffers, per_copy), expected)


def _copies_of(stacked: StackedExtractor, space, **kwargs) -> list:
    params, buffers = stacked.stacked_state()
    copies = []
    for i in range(stacked.n):
        copy_i = MiniGridFeaturesExtractor(space, **kwargs)
        copy_i.load_state_dict({k: v[i] for k, v in {**params, **buffers}.items()}, strict=False)
        copies.append(copy_i)
    return copies


def _repeated_missions_batch():
    env = _make("Primitives-UnlockPickup-v0")
    obs = [env.reset(seed=s % 3)[0] for s in range(7)]  # 7 rows, repeated missions
    batch = {k: th.as_tensor(np.stack([o[k] for o in obs])) for k in env.observation_space.spaces}
    return env.observation_space, preprocess_obs(batch, env.observation_space)


@pytest.mark.parametrize("deduplicate", [True, False])
def test_extractor_stacked_forward_matches_per_copy_encoding(deduplicate):
    # the ensemble's path (stacked_forward: grouped convolutions, batched GRU, distinct missions once) gives every
    # copy's per-sample features and gradients
    space, pre = _repeated_missions_batch()
    th.manual_seed(0)
    stacked = StackedExtractor(lambda: MiniGridFeaturesExtractor(space, deduplicate_missions=deduplicate), 3)
    copies = _copies_of(stacked, space, deduplicate_missions=False)
    out = stacked(pre)
    expected = th.stack([c(pre) for c in copies])
    th.testing.assert_close(out, expected)
    (out.square() * th.arange(out.shape[1])[None, :, None]).sum().backward()  # rows weighted differently
    (expected.square() * th.arange(out.shape[1])[None, :, None]).sum().backward()
    for name in stacked._names:
        grad = stacked.stacked_params[name.replace(".", "__")].grad
        th.testing.assert_close(grad, th.stack([dict(c.named_parameters())[name].grad for c in copies]), rtol=1e-4, atol=1e-5)
    # an empty batch
    assert stacked({k: v[:0] for k, v in pre.items()}).shape == (3, 0, stacked.features_dim)


def test_extractor_deduplicated_missions_same_features_and_gradients():
    space, pre = _repeated_missions_batch()
    th.manual_seed(0)
    fast = MiniGridFeaturesExtractor(space)
    slow = copy.deepcopy(fast)
    slow.deduplicate_missions = slow.cache_missions = False
    tokens, inverse, keys = fast._missions(pre)
    distinct = len({tuple(row) for row in pre["mission"].tolist()})
    assert 2 <= distinct < 7 and tokens.shape[0] == distinct and inverse is not None and len(keys) == distinct
    assert tokens.shape[1] == int((pre["mission"] != 0).sum(1).max())  # the trailing padding is not run
    th.testing.assert_close(fast(pre), slow(pre))
    fast(pre).sum().backward()
    slow(pre).sum().backward()
    for (name, a), b in zip(fast.named_parameters(), slow.parameters()):
        th.testing.assert_close(a.grad, b.grad, rtol=1e-4, atol=1e-5, msg=name)
    # missions that do not fit one integer per row (long missions, large vocabulary) take the row-wise unique
    long_space = copy.deepcopy(space)
    long_space["mission"] = spaces.Box(0, 21, (40,), np.int64)
    long_pre = {**pre, "mission": th.cat([pre["mission"], th.zeros(7, 30)], dim=1)}
    th.manual_seed(0)
    th.testing.assert_close(MiniGridFeaturesExtractor(long_space)(long_pre), slow(pre))


def test_extractor_mission_cache():
    space, pre = _repeated_missions_batch()
    th.manual_seed(0)
    ext = MiniGridFeaturesExtractor(space)
    reference = copy.deepcopy(ext)
    reference.cache_missions = False
    calls = []
    ext.gru.register_forward_hook(lambda *args: calls.append(1))
    with th.no_grad():
        first = ext(pre)
        second = ext({k: v[[2, 0]] for k, v in pre.items()})  # known missions: no encoding
    assert len(calls) == 1 and len(ext._cache) == len({tuple(row) for row in pre["mission"].tolist()})
    th.testing.assert_close(second, first[[2, 0]])
    with th.no_grad():  # a parameter update (in place, as the optimisers do) empties the cache
        ext.gru.hidden_to_hidden.weight.add_(0.1)
        reference.gru.hidden_to_hidden.weight.add_(0.1)
        th.testing.assert_close(ext(pre), reference(pre))
    assert len(calls) == 2
    ext(pre).sum().backward()  # with gradients the cache is not used: the GRU's parameters get their gradient
    assert len(calls) == 3 and ext.gru.hidden_to_hidden.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="cache_missions"):
        MiniGridFeaturesExtractor(space, cache_missions="yes")


def test_channels_first_wrapper_rejects_non_minigrid():
    with pytest.raises(TypeError, match="image"):
        ChannelsFirstImageWrapper(FourRoomsEnv())


def test_two_context_swaps_actions_and_labels():
    from sb3_primitives.envs import BENCHMARK_IDS, TwoContextCartPoleEnv

    assert "Primitives-TwoContext-v0" in BENCHMARK_IDS and "Primitives-TwoContext-v0" not in E.ENV_IDS
    env = gym.make("Primitives-TwoContext-v0")
    gym_check_env(env.unwrapped, skip_render_check=True)
    assert env.spec.max_episode_steps == 500
    seen = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        context = info["context"]
        seen.add(context)
        assert obs[4 + context] == 1.0 and obs[5 - context] == 0.0
        # Action 1 pushes right in context 0 and left in context 1: the pole's velocity after one push tells
        cart_velocity_before = obs[1]
        obs, _, _, _, info = env.step(1)
        assert info["context"] == context
        assert (obs[1] > cart_velocity_before) == (context == 0)
    assert seen == {0, 1}
    switching = TwoContextCartPoleEnv(switch_every=2)
    _, info = switching.reset(seed=0)
    contexts = [switching.step(0)[4]["context"] for _ in range(6)]
    start = info["context"]
    assert contexts == [start, start, 1 - start, 1 - start, start, start]
    with pytest.raises(ValueError, match="action must be 0 or 1"):
        switching.step(2)
    with pytest.raises(ValueError, match="switch_every"):
        TwoContextCartPoleEnv(switch_every=0)
