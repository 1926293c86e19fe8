"""README's two set-up commands and .ci/run must agree."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def readme_command(heading):
    text = (REPO / "README.md").read_text()
    match = re.search(rf"^#+ .*{re.escape(heading)}.*?```(?:bash|sh)?\n(.*?)```", text, re.S | re.M)
    assert match, f"README: no code block under a heading with {heading!r}"
    lines = [line for line in match.group(1).splitlines() if line.strip() and not line.startswith("#")]
    assert len(lines) == 1, f"README: the {heading!r} block should be one command line"
    return lines[0].strip()


def test_ci_runs_the_readme_test_command():
    command = readme_command("Run the tests")
    ci = (REPO / ".ci" / "run").read_text().splitlines()
    assert command in [line.strip() for line in ci], ".ci/run must run the README's test command verbatim"
    assert "pytest" in command


def test_readme_main_job_renders_a_fixture():
    command = readme_command("Run the main job")
    assert "pip install" in command and "photolattice " in command
    for path in re.findall(r"fixtures/\S+", command):
        assert (REPO / path).exists(), f"README names {path}, which does not exist"
