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


def _cli_options() -> dict:
    """Every command of the CLI (``encoder fit`` as one) with the option names it accepts."""
    import typer.main

    from nanotune.cli import app

    group = typer.main.get_command(app)
    out = {}

    def walk(cmd, prefix):
        subs = getattr(cmd, "commands", None)
        if subs:
            for n, c in subs.items():
                walk(c, f"{prefix} {n}".strip())
            return
        names = set()
        for p in cmd.params:
            names.update(getattr(p, "opts", ()))
            names.update(getattr(p, "secondary_opts", ()))
        out[prefix] = names

    walk(group, "")
    return out


def test_every_command_and_option_in_the_docs_exists():
    # the headings of docs/commands.md and every `nanotune CMD --option` in docs/ and the README name
    # commands and options the CLI has (a renamed option must not survive in the docs)
    import re

    cli = _cli_options()
    texts = [p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))] + [(ROOT / "README.md").read_text()]
    seen = 0
    for text in texts:
        for line in re.findall(r"nanotune ([a-z]+(?: fit)?)((?: [^`\n]*)?)", text):
            cmd, rest = line
            if cmd not in cli:
                continue  # prose ("nanotune's", "nanotune budget" is matched): only real commands count
            for opt in re.findall(r"(--[a-z][a-z0-9-]*)", rest.split("#")[0]):
                flags = {opt, f"--{opt[5:]}"} if opt.startswith("--no-") else {opt}
                assert flags & (cli[cmd] | {"--help"}), f"nanotune {cmd}: {opt} is in the docs, not in the CLI"
                seen += 1
    assert seen > 60
    for cmd in re.findall(r"^### `nanotune ([a-z]+(?: fit)?)", (ROOT / "docs" / "commands.md").read_text(), re.M):
        assert cmd in cli, f"docs/commands.md documents `nanotune {cmd}`, which the CLI does not have"
