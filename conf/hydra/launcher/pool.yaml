# exorun's launcher: the sweep's jobs on a pool of warm worker processes (exorun/app/launcher.py),
# each job composed once, in its worker, with the same run directory, .hydra/ and results as the
# basic launcher gives (docs/sweeps.md):
#   exorun -m hydra/launcher=pool hydra.launcher.n_jobs=2 user=p1,p2,p3 seed='range(12)'
_target_: hydra_plugins.exorun.PoolLauncher
# Worker processes at once; null: one per core. Each worker's BLAS/OpenMP pools get cores / n_jobs
# threads (at least 1) unless OMP_NUM_THREADS and the like are set.
n_jobs: null
