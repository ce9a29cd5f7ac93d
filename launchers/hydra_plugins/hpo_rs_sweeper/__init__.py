"""hpo-rs sweepers for Hydra (DEHB, random search): registered from this namespace package."""
