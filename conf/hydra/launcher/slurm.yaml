# SLURM cluster jobs through submitit: one single-core task per job.
# Use with: python -m experiments.train -m hydra/launcher=slurm +setup=pal,oblivious seed=0,1,2
defaults:
  - submitit_slurm
timeout_min: 240         # wall-clock limit per job
cpus_per_task: 1         # one core per job (torch_threads=1)
mem_gb: 4                # memory per job
nodes: 1
tasks_per_node: 1
partition: null          # your cluster's partition
array_parallelism: 64    # jobs running at once
