"""The README's set-up commands are the ones the project runs."""

from repro.paths import ROOT


def _indented_commands(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.startswith("    pip install")]


def test_ci_runs_exactly_the_readme_test_command() -> None:
    install_and_run, test = _indented_commands((ROOT / "README.md").read_text())
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert ci[-1] == test, "the README's test command is CI's last line"
    assert "pytest" in test and "pytest" not in install_and_run
