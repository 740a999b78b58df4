"""What the two Sec. V-B tests share: a cell's config composed as the app composes it, a
finished cell as the report reads it back, and the check that a bad config is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from experiments._app import CONF_DIR, Experiment, Run
from wbc._io import _plain


def compose_cell(name: str, overrides) -> object:
    """The config of a cell of experiment ``name`` (its schema + the config groups)."""
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(config_name=name, overrides=list(overrides))


def as_run(cfg, record: dict, folder, overrides=()) -> Run:
    """A finished cell as the report reads it back (the record through JSON)."""
    conf = OmegaConf.to_container(cfg, resolve=True)
    rec = json.loads(json.dumps(_plain(record)))
    return Run(conf, rec, tuple(overrides), Path(folder), 0.0)


def assert_refused(experiment: Experiment, check, cfg, error: type, param: str) -> None:
    """``cfg`` is refused with ``error`` naming ``param`` before any cell is made, and by
    the experiment's ``check`` (what a cell run on its own calls first)."""
    with pytest.raises(error) as e:
        experiment.cells(cfg, [])
    assert e.value.param == param
    with pytest.raises(error) as e:
        check(cfg)
    assert e.value.param == param
