"""Environments: upstream envs behind reward-term and task-objective wrappers."""

from hpo_rs.envs.registry import ENVS, env_adapter, make_env

__all__ = ["ENVS", "env_adapter", "make_env"]
