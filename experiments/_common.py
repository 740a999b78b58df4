"""What every experiment runner shares: its Hydra entry point and resumable result files."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from wbc._io import load_json, save_json
from wbc.errors import FileFormatError, WbcError

CONF_DIR = Path(__file__).resolve().parent / "conf"


def hydra_cli(config_name: str, run: Callable[[DictConfig], object]) -> Callable[[], None]:
    """The ``python -m experiments.<name>.run [overrides]`` entry point of an experiment:
    Hydra composes ``conf/<config_name>.yaml`` with the overrides (``-m`` for a sweep) and
    calls ``run(cfg)``; a library error ends the process with its message and status 2."""

    @hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base=None)
    def main(cfg: DictConfig) -> None:
        try:
            run(cfg)
        except WbcError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)

    return main


def cached_record(
    path: Path, compute: Callable[[], dict], cfg: DictConfig, *, kind: str, version: int
) -> tuple[dict, bool]:
    """The record saved at ``path``, or ``compute()`` saved there (with ``cfg``) if the file
    is missing or of another format or version. Returns ``(record, computed)``: a killed
    sweep started again redoes only what it had not saved."""
    if path.exists():
        try:
            return load_json(path, kind=kind, version=version), False
        except FileFormatError:
            pass  # written by another version: redo it
    rec = compute()
    save_json(
        path,
        {"config": OmegaConf.to_container(cfg, resolve=True), **rec},
        kind=kind,
        version=version,
    )
    return rec, True
