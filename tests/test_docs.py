"""The docs: the generated configuration reference is current, the README stays a newcomer's page."""

from pathlib import Path

from nanotune.config.reference import reference

ROOT = Path(__file__).resolve().parents[1]


def test_configuration_reference_is_current():
    committed = (ROOT / "docs" / "configuration.md").read_text()
    assert committed == reference(), "stale: run python -m nanotune.config.reference > docs/configuration.md"


def test_readme_is_short_and_starts_with_the_quick_start():
    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) <= 8192
    assert "## Quick start" in text.split("\n## ")[0] + "\n## " + text.split("\n## ")[1][:20]
    assert 'pip install . && nanotune budget configs/pechgraber2024.yaml' in text
    assert 'pip install ".[test]" && pytest' in text


def test_every_linked_doc_exists():
    text = (ROOT / "README.md").read_text()
    import re

    for link in re.findall(r"\]\((docs/[^)]+)\)", text):
        assert (ROOT / link).is_file(), link
