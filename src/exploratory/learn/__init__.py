"""Model-free learning of the optimal exploratory policy: the black-box environment,
the learners, their scoring, and the optional SAC baseline."""

from .env import ENV_ID, LQEnv, LQVectorEnv, register_envs

register_envs()

__all__ = ["ENV_ID", "LQEnv", "LQVectorEnv", "register_envs"]
