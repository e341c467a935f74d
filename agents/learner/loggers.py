"""Where a training run's scalars go: its CSV record and, when asked, one of torchrl's loggers.

The CSV record (``train.csv``, ``eval.csv``) is always kept: rows live in memory and are
written atomically with each checkpoint, so the files always match the state a resumed run
starts from, and the plots and scripts read them. ``run.logger`` (``--logger``) adds a live
view through torchrl's loggers (``torchrl.record.loggers.get_logger``), in offline modes only:
nothing leaves the machine while a run trains.

==============  ============================================  ==================================
``run.logger``  what is written                               needs
==============  ============================================  ==================================
csv (default)   the CSV record alone                          nothing more
tensorboard     TensorBoard events in ``OUT/tensorboard/NAME``  ``pip install -e '.[tensorboard]'``
wandb           an offline W&B run in ``OUT/wandb/``          ``pip install -e '.[wandb]'``
                (``wandb sync`` uploads it later)
mlflow          an MLflow file store in ``OUT/mlruns/``       ``pip install -e '.[mlflow]'``
==============  ============================================  ==================================
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from mjdrive.files import write_text_atomically

LOGGERS = ("csv", "tensorboard", "wandb", "mlflow")
_PACKAGES = {"tensorboard": "tensorboard", "wandb": "wandb", "mlflow": "mlflow"}


def check_logger(kind: str) -> None:
    if kind not in LOGGERS:
        raise ValueError(f"run.logger must be one of {', '.join(LOGGERS)}, got {kind!r}")


def make_logger(kind: str, out: Path, experiment: str):
    """torchrl's logger of ``kind`` writing under the run directory ``out`` (offline), or None
    for ``csv`` (the CSV record is the CSV log)."""
    check_logger(kind)
    if kind == "csv":
        return None
    from torchrl.record.loggers import get_logger

    options = {
        "tensorboard": {},
        "wandb": {"wandb_kwargs": {"offline": True, "save_dir": str(out), "project": "mjdrive"}},
        "mlflow": {"mlflow_kwargs": {"tracking_uri": (out / "mlruns").resolve().as_uri()}},
    }[kind]
    try:
        return get_logger(kind, logger_name=str(out / kind), experiment_name=experiment, **options)
    except ImportError as error:
        raise ImportError(f"run.logger={kind} needs the {_PACKAGES[kind]} package: "
                          f"pip install -c constraints.txt -e '.[{kind}]' ({error})") from None


def flush_logger(logger, finished: bool = False) -> None:
    """Write out what ``logger`` (a torchrl logger, or None) holds; with ``finished``, close it."""
    experiment = getattr(logger, "experiment", None)
    for method in (("close", "finish") if finished else ("flush",)):
        call = getattr(experiment, method, None)
        if callable(call):
            call()
            return


class CSVLog:
    """Rows of scalars kept in memory and written out as CSV (atomically) with each checkpoint;
    each row also goes to ``logger`` (a torchrl logger, or None) as ``STEM/column`` at its frames."""

    def __init__(self, path: Path, rows: list[dict] | None = None, logger=None):
        self.path, self.rows, self.logger = path, rows or [], logger

    def add(self, row: dict) -> None:
        self.rows.append(row)
        if self.logger is not None:
            for key, value in row.items():
                if key != "frames" and not (isinstance(value, float) and math.isnan(value)):
                    self.logger.log_scalar(f"{self.path.stem}/{key}", value, step=row["frames"])

    def write(self) -> None:
        if not self.rows:
            return
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(self.rows[0]))
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomically(self.path, text.getvalue())
