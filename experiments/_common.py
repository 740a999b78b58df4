"""What every experiment runner shares: its Hydra entry point and resumable result files."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path

import hydra
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from wbc._io import _plain, load_json, save_json
from wbc.errors import FileFormatError, WbcError

CONF_DIR = Path(__file__).resolve().parent / "conf"

#: Config keys that do not change what one reproduction computes (how many there are, where
#: they go): a saved record made with other values of these is still valid.
NOT_IN_RECORD_KEY = ("n_reproductions", "out", "hydra")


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


def compose_config(config_name: str, overrides=()) -> DictConfig:
    """``conf/<config_name>.yaml`` composed with Hydra ``overrides`` (as on the command line)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name=config_name, overrides=list(overrides))


def record_config(cfg: DictConfig) -> dict:
    """The configuration a record is valid for, in its saved (JSON) form."""
    conf = OmegaConf.to_container(cfg, resolve=True)
    conf = {k: v for k, v in conf.items() if k not in NOT_IN_RECORD_KEY}
    return json.loads(json.dumps(_plain(conf)))


def cached_record(
    path: Path, compute: Callable[[], dict], cfg: DictConfig, *, kind: str, version: int
) -> tuple[dict, bool]:
    """The record saved at ``path`` if it was made with the same configuration (every key but
    :data:`NOT_IN_RECORD_KEY`), else ``compute()``, saved there with the configuration.
    Files of another format, version or configuration are redone. Returns
    ``(record, computed)``: a killed sweep started again redoes only what it had not saved."""
    conf = record_config(cfg)
    if path.exists():
        try:
            doc = load_json(path, kind=kind, version=version)
            if doc.get("config") == conf:
                return doc, False
        except FileFormatError:
            pass  # written by another version: redo it
    rec = compute()
    save_json(path, {"config": conf, **rec}, kind=kind, version=version)
    return rec, True
