from pathlib import Path

import pytest

from nanotune.config import load_config
from nanotune.plant.vca import equivalent_parameters

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "pechgraber2024.yaml"


@pytest.fixture(scope="session")
def paper_cfg():
    return load_config(PAPER).config


@pytest.fixture(scope="session")
def paper_params(paper_cfg):
    return equivalent_parameters(paper_cfg.plant.values())
