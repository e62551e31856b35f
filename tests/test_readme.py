"""The README's set-up commands and .ci/run stay in step."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _commands():
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```bash\n(.+?)\n```", text)


def test_readme_starts_with_two_setup_commands():
    cmds = _commands()
    assert len(cmds) >= 2
    assert cmds[0].startswith("python -m pip install -e . && python -m amb_design")
    assert cmds[1] == 'python -m pip install -e ".[test]" && python -m pytest'


def test_ci_runs_the_readme_test_command_as_written():
    ci = (ROOT / ".ci" / "run").read_text()
    assert _commands()[1] in ci.splitlines()


def test_readme_python_example_runs():
    """The README's Python tour runs as written (plots on the Agg backend)."""
    import matplotlib.pyplot as plt

    text = (ROOT / "README.md").read_text()
    code = re.findall(r"```python\n(.+?)\n```", text, flags=re.S)[0]
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["m"].summary()["peak_tilt_deg"] > 0
    assert ns["ff"].status == "optimal"
    plt.close("all")


def test_ruff_lint_and_format_are_clean():
    import subprocess
    import sys

    for args in (["check", "."], ["format", "--check", "."]):
        r = subprocess.run(
            [sys.executable, "-m", "ruff", *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=False,
        )
        assert r.returncode == 0, r.stdout + r.stderr
