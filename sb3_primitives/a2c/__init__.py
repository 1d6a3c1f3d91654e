from sb3_primitives.a2c.a2c import PrimitivesA2C
from sb3_primitives.a2c.policies import CnnPolicy, MlpPolicy, MultiInputPolicy

__all__ = ["CnnPolicy", "MlpPolicy", "MultiInputPolicy", "PrimitivesA2C"]
