"""Run loggers: wandb (offline by default) or none. Local files are written either way.

We call wandb directly rather than through ``torchrl.record.loggers.WandbLogger``:
that class logs one scalar per call, has no summary or image API, and sets
``WANDB_MODE`` for the whole process. If wandb fails at any point we warn and
go on with the local files.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any


class NoLogger:
    """Logs nothing."""

    def log(self, metrics: dict[str, float], step: int) -> None:
        pass

    def log_summary(self, summary: dict[str, Any]) -> None:
        pass

    def log_image(self, key: str, path: Path) -> None:
        pass

    def finish(self) -> None:
        pass


class WandbLogger(NoLogger):
    """One wandb run per Hydra job, closed with ``wandb.finish()``."""

    def __init__(
        self,
        run_dir: Path,
        config: dict,
        name: str,
        mode: str = "offline",
        project: str = "pal-zoo",
        entity: str | None = None,
        group: str | None = None,
        tags: list[str] | None = None,
    ):
        self._run = None
        try:
            import wandb

            os.environ.setdefault("WANDB_SILENT", "true")
            self._wandb = wandb
            self._run = wandb.init(
                mode=mode,
                dir=str(run_dir),
                config=config,
                name=name,
                project=project,
                entity=entity,
                group=group,
                tags=list(tags or []),
                reinit="finish_previous",
            )
        except Exception as err:  # noqa: BLE001 - logging must never stop a run
            warnings.warn(f"wandb logging disabled: {err}", stacklevel=2)
            self._run = None

    def _safely(self, fn, *args, **kwargs) -> None:
        if self._run is None:
            return
        try:
            fn(*args, **kwargs)
        except Exception as err:  # noqa: BLE001
            warnings.warn(f"wandb logging failed, going on without it: {err}", stacklevel=3)
            self._run = None

    def log(self, metrics: dict[str, float], step: int) -> None:
        self._safely(lambda: self._run.log(metrics, step=step))

    def log_summary(self, summary: dict[str, Any]) -> None:
        def write():
            for k, v in summary.items():
                self._run.summary[k] = v

        self._safely(write)

    def log_image(self, key: str, path: Path) -> None:
        self._safely(lambda: self._run.log({key: self._wandb.Image(str(path))}))

    def finish(self) -> None:
        if self._run is not None:
            self._safely(self._run.finish)
            self._run = None


def make_logger(backend: str, run_dir: Path, config: dict, name: str, **kwargs) -> NoLogger:
    if backend == "none":
        return NoLogger()
    if backend == "wandb":
        return WandbLogger(run_dir, config, name, **kwargs)
    raise ValueError(f"logger.backend must be one of ('wandb', 'none'), got {backend!r}")
