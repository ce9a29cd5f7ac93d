"""Environments: upstream envs behind reward-term and task-objective wrappers."""

from hpo_rs.envs.registry import ENVS, complete_env, env_adapter, make_env

__all__ = ["ENVS", "complete_env", "env_adapter", "make_env"]
