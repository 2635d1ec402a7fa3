# Local parallel jobs through joblib: one process per job, one torch thread each.
# Use with: python -m experiments.train -m hydra/launcher=local_parallel +setup=pal seed=0,1
defaults:
  - joblib
n_jobs: 2                # parallel jobs (one per core)
backend: loky            # process-based workers
prefer: processes
