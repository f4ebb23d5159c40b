"""Model-free learning of the optimal exploratory policy: the black-box environment,
the learners, their scoring, and the optional SAC baseline.

The environments need gymnasium (the ``learn`` extra); without it this package still imports,
and so do its pure-NumPy modules (``scoring``, ``dynamics``, ``critic``, ``transitions``).
"""

try:
    from .env import ENV_ID, LQEnv, LQVectorEnv, register_envs
except ModuleNotFoundError as e:  # no gymnasium: the scores, fits and critic still import
    if e.name != "gymnasium":
        raise
    __all__: list[str] = []
else:
    register_envs()
    __all__ = ["ENV_ID", "LQEnv", "LQVectorEnv", "register_envs"]
