"""How work is launched: the Hydra sweeper plugin(s) and the campaign driver."""
