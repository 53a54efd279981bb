"""Running a case: the solver loop, the parallel context (serial is its null case), long-run control
(checkpoints, signals, progress, outputs as observers), the guards, files and the run cache."""
