# No search: train the configuration as composed (search spaces arrive with the sweeper).
name: none
