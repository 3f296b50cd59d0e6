"""The README's Python example runs as written."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_python_api_example_runs() -> None:
    text = README.read_text()
    block = re.search(r"```python\n(.*?)```", text[text.index("## Python API") :], re.S).group(1)
    scope: dict = {}
    exec(compile(block, str(README), "exec"), scope)  # noqa: S102 (the project's own README)
    assert scope["summary"]["success"] and scope["least"].feasible
    assert scope["A_h"].shape == (12, 12) and scope["B_h"].shape == (12, 24)
