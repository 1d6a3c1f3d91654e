from sb3_primitives.ppo.policies import CnnPolicy, MlpPolicy, MultiInputPolicy
from sb3_primitives.ppo.ppo import PrimitivesPPO

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "PrimitivesPPO"]
