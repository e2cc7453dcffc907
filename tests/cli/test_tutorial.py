"""docs/tutorial.md: every command on the page runs, in turn, in an empty folder, and the
pictures they make are the page's (``TSVPOV_UPDATE_REFS=1`` writes them into docs/tutorial)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).parent.parent.parent / "docs"


@pytest.mark.slow
def test_the_tutorials_commands_run_and_make_its_pictures(tmp_path, compare_image):
    text = (DOCS / "tutorial.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, re.S)
    shown = re.findall(r"!\[[^\]]*\]\(tutorial/([\w-]+)\.png\)", text)
    assert len(blocks) == 5 and len(shown) == 5
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    for block in blocks:
        result = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=tmp_path, env=env,
                                capture_output=True, text=True)
        assert result.returncode == 0, f"{block}\n{result.stdout}\n{result.stderr}"
    for name in shown:
        compare_image(tmp_path / "tutorial" / f"{name}.png", name, references=DOCS / "tutorial")
