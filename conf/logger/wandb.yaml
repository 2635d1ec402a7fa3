# @package logger
backend: wandb           # log config, per-second metrics, summary and figure to wandb
mode: offline            # offline (no network; `wandb sync <run_dir>/wandb/offline-run-*` later) | online | disabled
project: pal-zoo         # wandb project
entity: null             # wandb entity (team or user); null: your default
group: null              # wandb group; null: the setup name
tags: []                 # wandb tags
