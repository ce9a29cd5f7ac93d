"""Terms functions as a user writes them for `env.reward.terms_fn` (docs/your-environment.md)."""
