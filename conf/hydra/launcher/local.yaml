# The local default launcher: runs jobs in this process (the sweeper issue adds parallel
# local execution through submitit).
defaults:
  - basic
