"""Environments: upstream envs behind reward-term and task-objective wrappers."""

from hpo_rs.envs.registry import ENV_FACTORIES, make_env

__all__ = ["ENV_FACTORIES", "make_env"]
