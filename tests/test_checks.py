"""The one family of option checks (sb3_primitives.common.checks), directly and through the public API of the package."""

import math

import numpy as np
import pytest
from stable_baselines3 import PPO as FlatPPO
from stable_baselines3.common.env_util import make_vec_env

from sb3_primitives.analysis.evaluation import evaluate_success, wilson_interval
from sb3_primitives.analysis.video import annotate_frame
from sb3_primitives.common.checks import (
    OptionError,
    check_bool,
    check_choice,
    check_float,
    check_indices,
    check_int,
    check_int_list,
    check_optional,
)
from sb3_primitives.envs import FourRoomsEnv, MovingBanditsEnv
from sb3_primitives.tools.continual import Stage, four_rooms_stages, run_continual


def refused(check, *args, match: str, **kwargs) -> OptionError:
    with pytest.raises(OptionError, match=match) as info:
        check(*args, **kwargs)
    return info.value


def test_option_error_is_value_and_type_error():
    assert issubclass(OptionError, ValueError) and issubclass(OptionError, TypeError)
    with pytest.raises(ValueError):
        check_int("n", "3")
    with pytest.raises(TypeError):
        check_int("n", "3")


@pytest.mark.parametrize("value", [True, False, np.bool_(True), np.bool_(False)])
def test_check_bool_accepts_bools(value):
    result = check_bool("flag", value)
    assert type(result) is bool and result == bool(value)


@pytest.mark.parametrize("value", ["False", "True", 1, 0, None, np.int64(1), 1.0])
def test_check_bool_refuses_others(value):
    error = refused(check_bool, "flag", value, match="flag must be a bool")
    assert repr(value) in str(error)


@pytest.mark.parametrize("value", [3, np.int64(3), np.int32(3), np.uint8(3)])
def test_check_int_accepts_python_and_numpy_integers(value):
    result = check_int("n_steps", value, minimum=1)
    assert type(result) is int and result == 3


@pytest.mark.parametrize("value", [True, False, np.bool_(True), 3.0, np.float32(3.0), "3", None, [3]])
def test_check_int_refuses_bools_floats_and_strings(value):
    refused(check_int, "n_steps", value, match="n_steps must be an integer")


def test_check_int_range():
    assert check_int("n", 0, minimum=0, maximum=2) == 0 and check_int("n", 2, minimum=0, maximum=2) == 2
    refused(check_int, "n", -1, minimum=0, match=r"n must be an integer >= 0, got -1")
    refused(check_int, "n", 3, minimum=0, maximum=2, match=r"n must be an integer >= 0 and <= 2, got 3")
    refused(check_int, "n", np.int64(9), maximum=2, match=r"<= 2")


@pytest.mark.parametrize("value", [0.5, np.float32(0.5), np.float64(0.5), np.float16(0.5)])
def test_check_float_accepts_numpy_floats(value):
    result = check_float("ratio", value, minimum=0.0, maximum=1.0)
    assert type(result) is float and result == 0.5


def test_check_float_accepts_integers():
    assert check_float("coef", 2) == 2.0 and check_float("coef", np.int64(2)) == 2.0


@pytest.mark.parametrize(
    "value", [True, np.bool_(False), math.nan, math.inf, -math.inf, np.float32("nan"), np.float64("inf"), "0.5", None]
)
def test_check_float_refuses_bools_strings_and_non_finite(value):
    refused(check_float, "ratio", value, match="ratio must be a finite number")


def test_check_float_bounds():
    assert check_float("p", 0.0, minimum=0.0) == 0.0
    refused(check_float, "p", 0.0, minimum=0.0, min_inclusive=False, match=r"p must be a finite number > 0, got 0.0")
    refused(check_float, "p", 1.5, minimum=0.0, maximum=1.0, match=r">= 0 and <= 1, got 1.5")
    refused(check_float, "p", 0.5, maximum=0.5, max_inclusive=False, match=r"< 0.5")


def test_check_choice():
    assert check_choice("mode", "sparse", ("sparse", "dense")) == "sparse"
    assert check_choice("mode", np.str_("dense"), ("sparse", "dense")) == "dense"
    refused(
        check_choice, "mode", "shaped", ("sparse", "dense"), match=r"mode must be one of \('sparse', 'dense'\), got 'shaped'"
    )
    refused(check_choice, "mode", None, ("sparse", "dense"), match="mode must be one of")
    refused(check_choice, "mode", 0, ("sparse", "dense"), match="mode must be one of")


@pytest.mark.parametrize("value", [[1, 2], (1, 2), np.array([1, 2]), np.array([1, 2], dtype=np.uint8), [np.int64(1), 2]])
def test_check_int_list_accepts_lists_tuples_and_integer_arrays(value):
    result = check_int_list("net_arch", value, minimum=1)
    assert result == [1, 2] and all(type(entry) is int for entry in result)


def test_check_int_list_none_and_empty():
    assert check_int_list("copies", None, allow_none=True) == []
    assert check_int_list("copies", []) == []
    refused(check_int_list, "copies", None, match="copies must be a list of integers")


@pytest.mark.parametrize(
    "value, match",
    [
        ([True], "the entry True"),
        ([1, np.bool_(False)], r"the entry (np\.)?False"),
        ([1.0], "the entry 1.0"),
        (["1"], "the entry '1'"),
        ([0], "the entry 0"),  # minimum 1
        (np.array([1.0, 2.0]), "an array of float64"),
        (np.array([True]), "an array of bool"),
        (np.array([[1, 2]]), r"\(1, 2\)"),
        ("12", "got '12'"),
        (3, "got 3"),
    ],
)
def test_check_int_list_refuses(value, match):
    error = refused(check_int_list, "net_arch", value, minimum=1, match=match)
    assert str(error).startswith("net_arch must be a list of integers >= 1")


@pytest.mark.parametrize("value", [1, np.int64(1), [1], (1,), np.array([1]), np.array(1)])
def test_check_indices_accepts_one_or_many(value):
    assert check_indices("copies", value, n=3) == [1]


def test_check_indices_refuses():
    assert check_indices("copies", [0, 2], n=3) == [0, 2]
    refused(check_indices, "copies", 3, n=3, match=r"copies: primitive index 3 is out of range, allowed 0..2")
    refused(check_indices, "copies", [-1], n=3, match="out of range")
    refused(check_indices, "copies", [1, 1], n=3, match="copies must not repeat a primitive")
    assert check_indices("copies", [1, 1], n=3, allow_repeats=True) == [1, 1]
    refused(check_indices, "copies", True, n=3, match="copies must be a list of integers")
    refused(check_indices, "copies", [0.0], n=3, match="copies must be a list of integers")


def test_check_optional():
    assert check_optional(check_int, "seed", None, minimum=0) is None
    assert check_optional(check_int, "seed", np.int64(4), minimum=0) == 4
    refused(check_optional, check_int, "seed", -1, minimum=0, match=r"seed must be None or an integer >= 0, got -1")
    refused(check_optional, check_choice, "render_mode", "human", ("rgb_array",), match=r"render_mode must be None or one of")


# --- through the public API -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flat_model():
    return FlatPPO("MlpPolicy", "CartPole-v1", n_steps=8, batch_size=8, device="cpu", seed=0)


def test_evaluate_success_takes_numpy_integers(flat_model):
    result = evaluate_success(flat_model, make_vec_env("CartPole-v1", n_envs=1, seed=0), n_episodes=np.int64(3))
    assert result.n_episodes == 3
    assert wilson_interval(np.int64(3), np.int32(4)) == wilson_interval(3, 4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_episodes": True}, "n_episodes must be an integer >= 1, got True"),
        ({"n_episodes": 2.0}, "n_episodes must be an integer"),
        ({"n_episodes": 0}, "n_episodes must be an integer >= 1, got 0"),
        ({"deterministic": "False"}, "deterministic must be a bool"),
    ],
)
def test_evaluate_success_refuses_bad_options(flat_model, kwargs, match):
    with pytest.raises(OptionError, match=match):
        evaluate_success(flat_model, flat_model.get_env(), **kwargs)
    with pytest.raises(OptionError, match="n_success must be an integer >= 0 and <= 4"):
        wilson_interval(5, 4)
    with pytest.raises(OptionError, match="n_trials"):
        wilson_interval(True, True)


def test_env_options_take_numpy_scalars():
    env = FourRoomsEnv(num_goals=np.int64(4), max_steps=np.int32(10), success_prob=np.float32(0.5))
    assert env.max_steps == 10 and type(env.max_steps) is int and env.success_prob == 0.5 and len(env.goals) == 4
    env = FourRoomsEnv(goals=np.array([[1, 1], [11, 11]]))
    assert env.goals == ((1, 1), (11, 11))
    bandits = MovingBanditsEnv(max_steps=np.int64(5), step_size=np.float32(10.0))
    assert bandits.step_size == 10.0 and bandits.max_steps == 5


@pytest.mark.parametrize(
    "factory, kwargs, match",
    [
        (FourRoomsEnv, {"max_steps": True}, "max_steps must be an integer >= 1, got True"),
        (FourRoomsEnv, {"success_prob": math.nan}, "success_prob must be a finite number >= 0 and <= 1"),
        (FourRoomsEnv, {"num_goals": 4.0}, "num_goals must be an integer"),
        (FourRoomsEnv, {"goals": [(1.5, 1)]}, "goals must be a list of integers"),
        (FourRoomsEnv, {"render_mode": "human"}, "render_mode must be None or one of"),
        (MovingBanditsEnv, {"step_size": True}, "step_size must be a finite number > 0"),
        (MovingBanditsEnv, {"world_size": math.inf}, "world_size must be a finite number > 0"),
        (MovingBanditsEnv, {"num_points": np.bool_(True)}, "num_points must be an integer"),
    ],
)
def test_env_options_refused(factory, kwargs, match):
    with pytest.raises(OptionError, match=match):
        factory(**kwargs)


def test_continual_and_video_options():
    stage = Stage("CartPole-v1", np.float32(0.5), np.int64(10))
    assert type(stage.threshold) is float and type(stage.max_timesteps) is int
    assert [s.max_timesteps for s in four_rooms_stages(np.array([1, 2, 3]))] == [1, 2, 3]
    assert [s.max_timesteps for s in four_rooms_stages(np.int64(7))] == [7, 7, 7]
    with pytest.raises(OptionError, match="threshold must be a finite number >= 0 and <= 1, got True"):
        Stage("CartPole-v1", True, 10)
    with pytest.raises(OptionError, match="max_timesteps must be an integer >= 1, got True"):
        four_rooms_stages(True)
    with pytest.raises(OptionError, match=r"max_timesteps must be a list of integers >= 1, got the entry 2\.5"):
        four_rooms_stages([1, 2.5, 3])
    frame = annotate_frame(np.zeros((8, 8, 3), dtype=np.uint8), np.ones(2) / 2, chosen=np.int64(1), max_height=np.int32(64))
    assert frame.ndim == 3
    with pytest.raises(OptionError, match="chosen must be an integer >= 0 and <= 1, got True"):
        annotate_frame(np.zeros((8, 8, 3), dtype=np.uint8), np.ones(2) / 2, chosen=True)
    with pytest.raises(OptionError, match="max_height must be None or an integer >= 1, got 0"):
        annotate_frame(np.zeros((8, 8, 3), dtype=np.uint8), np.ones(2) / 2, chosen=0, max_height=0)


def test_run_continual_refuses_bad_options(flat_model):
    stages = [Stage("CartPole-v1", 1.0, 8)]
    with pytest.raises(OptionError, match="deterministic must be a bool"):
        run_continual(flat_model, stages, deterministic="False")
    with pytest.raises(OptionError, match=r"n_eval_episodes must be an integer >= 1, got 2\.0"):
        run_continual(flat_model, stages, n_eval_episodes=2.0)
    with pytest.raises(OptionError, match="seed must be None or an integer >= 0"):
        run_continual(flat_model, stages, seed=-1)
