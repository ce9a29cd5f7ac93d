# No experiment tracking (the default): the run record holds every evaluation anyway.
name: none
