# A landscape grid's table (launchers/landscape.py): when the basic sweeper's multirun ends,
# every job's record goes into `landscape.table`, one row per (hyperparameter, weight) point.
landscape_table:
  _target_: launchers.landscape.LandscapeTable
  table: ${landscape.table}
  hyperparameter: ${landscape.hyperparameter}
  weight: ${landscape.weight}
