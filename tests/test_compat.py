"""Models saved by sb3-primitives 0.1.0 load (their state dicts are converted), and the copied SB3 code is guarded."""

import hashlib
import inspect
import json
import pathlib

import numpy as np
import pytest
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from sb3_primitives import A2C, PPO, RecurrentPrimitivesPPO
from sb3_primitives.common.on_policy_algorithm import SB3_SOURCE_HASHES, SB3_VERSION

DATA = pathlib.Path(__file__).parent / "data"


@pytest.mark.parametrize(
    "algo, name, key",
    [
        (PPO, "ppo_cartpole_v0_1_0", "cartpole"),
        (A2C, "a2c_pendulum_v0_1_0", "pendulum"),
        (PPO, "ppo_cartpole_defaults_v0_1_0", "cartpole_defaults"),  # 0.1.0's default latent_dim (16), not saved
    ],
)
def test_load_v0_1_0_model(algo, name, key, tmp_path):
    """Two layouts: default (trunks fused on load) and pi / vf of different sizes with a learned gate, unshared extractors."""
    expected = json.loads((DATA / "v0_1_0_expected.json").read_text())[key]
    with pytest.warns(UserWarning, match="0.1.0"):
        model = algo.load(DATA / f"{name}.zip")
    obs = np.asarray(expected["obs"], dtype=np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(actions, np.asarray(expected["actions"]), rtol=1e-5, atol=1e-6)
    with th.no_grad():
        values = model.policy.predict_values(th.as_tensor(obs)).squeeze(-1).numpy()
    np.testing.assert_allclose(values, np.asarray(expected["values"]), rtol=1e-5, atol=1e-5)
    model.save(tmp_path / "new.zip")  # the new layout, loaded without a warning
    reloaded = algo.load(tmp_path / "new.zip")
    np.testing.assert_allclose(reloaded.predict(obs, deterministic=True)[0], actions)


@pytest.mark.parametrize(
    "algo, key", [(PPO, "ppo_cartpole"), (A2C, "a2c_pendulum"), (RecurrentPrimitivesPPO, "recurrent_ppo_cartpole")]
)
def test_load_v0_2_0_model(algo, key, tmp_path):
    """Saved by 0.2.0 (no encoder_mean in policy_kwargs): loads with its linear mean layer, the same actions and values,
    from a path and from a stream; saved again, the option is stored."""
    expected = json.loads((DATA / "v0_2_0_expected.json").read_text())[key]
    model = algo.load(DATA / f"{key}_v0_2_0.zip")
    assert model.policy.encoder_mean == "linear" and model.policy.information_cost == "sum"
    assert model.policy.encoder_log_std_max == 2.0 and model.policy.deterministic_action == "argmax"
    obs = np.asarray(expected["obs"], dtype=np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(actions, np.asarray(expected["actions"]), rtol=1e-5, atol=1e-6)
    if expected["values"] is not None:
        with th.no_grad():
            values = model.policy.predict_values(th.as_tensor(obs)).squeeze(-1).numpy()
        np.testing.assert_allclose(values, np.asarray(expected["values"]), rtol=1e-5, atol=1e-5)
    with open(DATA / f"{key}_v0_2_0.zip", "rb") as stream:
        np.testing.assert_allclose(algo.load(stream).predict(obs, deterministic=True)[0], actions)
    model.save(tmp_path / "new.zip")
    reloaded = algo.load(tmp_path / "new.zip")
    assert reloaded.policy_kwargs["encoder_mean"] == "linear" and reloaded.policy_kwargs["information_cost"] == "sum"
    np.testing.assert_allclose(reloaded.predict(obs, deterministic=True)[0], actions)


def test_load_v0_3_0_model(tmp_path):
    """Saved by 0.3.0 (no encoder_log_std_max): keeps its log-std clamp at 2, so the selection weights of states whose
    encoder log-std is above the 0.4 default (-3) are unchanged; saved again, the clamp is stored."""
    expected = json.loads((DATA / "v0_3_0_expected.json").read_text())["ppo_pendulum"]
    model = PPO.load(DATA / "ppo_pendulum_v0_3_0.zip")
    assert model.policy.encoder_log_std_max == 2.0 and model.policy.encoder_log_std_init == -3.0
    assert model.policy.deterministic_action == "argmax"  # not saved before 0.7: the rule it acted by
    assert model.reward_split is True  # 0.3's default update, saved with the model (0.4: False)
    assert model.reward_share_scale == "none"  # not saved by 0.3: its raw rewards in the reward-share term
    assert model.reward_share_coef == 1.0  # saved with the model (0.5 default: 0.1)
    obs = th.as_tensor(np.asarray(expected["obs"], dtype=np.float32))
    with th.no_grad():
        outputs = model.policy.ensemble(obs)
    assert (outputs.log_std > -3.0).any(), "the fixture must have log-stds above -3 for this test to mean anything"
    th.testing.assert_close(outputs.log_alpha, th.as_tensor(expected["log_alpha"]), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(model.predict(obs.numpy(), deterministic=True)[0], expected["actions"], rtol=1e-5, atol=1e-6)
    model.save(tmp_path / "new.zip")
    reloaded = PPO.load(tmp_path / "new.zip")
    assert reloaded.policy_kwargs["encoder_log_std_max"] == 2.0 and reloaded.reward_share_scale == "none"
    assert reloaded.reward_share_coef == 1.0


def _source_hash(function) -> str:
    return hashlib.sha256(inspect.getsource(function).encode()).hexdigest()[:16]


def test_copied_sb3_code_matches_installed_sb3():
    """The one copy of SB3's collect_rollouts and PPO.train's epoch loop (common/on_policy_algorithm.py), the rest of
    PPO.train (common/on_policy.py) and predict: an SB3 upgrade that changes them must be noticed."""
    sources = {
        "OnPolicyAlgorithm.collect_rollouts": OnPolicyAlgorithm.collect_rollouts,
        "PPO.train": sb3.PPO.train,
        "A2C.train": sb3.A2C.train,
        "BasePolicy.predict": sb3.common.policies.BasePolicy.predict,
    }
    changed = [name for name, function in sources.items() if _source_hash(function) != SB3_SOURCE_HASHES[name]]
    assert not changed, (
        f"stable-baselines3 {sb3.__version__} changed {changed} (the copies follow {SB3_VERSION}): port the changes into "
        "sb3_primitives/common/on_policy_algorithm.py / on_policy.py / policies.py, then update SB3_SOURCE_HASHES"
    )


def test_copied_sb3_contrib_code_matches_installed_sb3_contrib():
    """recurrent/on_policy.py (the rollout hooks) and recurrent/policies.py reproduce sb3-contrib's recurrent rollouts
    and predict."""
    import sb3_contrib
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    from sb3_primitives.recurrent.on_policy import SB3_CONTRIB_SOURCE_HASHES, SB3_CONTRIB_VERSION

    sources = {
        "RecurrentPPO.collect_rollouts": sb3_contrib.RecurrentPPO.collect_rollouts,
        "RecurrentActorCriticPolicy.predict": RecurrentActorCriticPolicy.predict,
    }
    changed = [name for name, function in sources.items() if _source_hash(function) != SB3_CONTRIB_SOURCE_HASHES[name]]
    assert not changed, (
        f"sb3-contrib {sb3_contrib.__version__} changed {changed} (the copies follow {SB3_CONTRIB_VERSION}): port the "
        "changes into sb3_primitives/recurrent/, then update SB3_CONTRIB_SOURCE_HASHES"
    )
