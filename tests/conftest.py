from pathlib import Path

import pytest

from nanotune.config import load_config

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "pechgraber2024.yaml"


@pytest.fixture(scope="session")
def paper_cfg():
    return load_config(PAPER).config


@pytest.fixture(scope="session")
def paper_params(paper_cfg):
    return paper_cfg.plant.equivalent()
