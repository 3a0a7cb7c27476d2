"""Environment API: `BatchEnv` for training, `parallel_env` and `aec_env` (PettingZoo) for
everyone else."""

from ism_lab.env.batch import ACTION_NVEC, BatchEnv, observation_layout, observation_size

__all__ = ["ACTION_NVEC", "BatchEnv", "observation_layout", "observation_size", "parallel_env", "aec_env"]


def parallel_env(*args, **kwargs):
    from ism_lab.env.parallel import parallel_env as make

    return make(*args, **kwargs)


def aec_env(**kwargs):
    from ism_lab.env.parallel import env as make

    return make(**kwargs)
