"""The code of docs/python.md runs as written (its ```python blocks, in order, in one namespace;
```python skip blocks are shown only: they start sweeps)."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_the_python_page_runs(capsys):
    text = (ROOT / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 2
    ns = {}
    for b in blocks:
        exec(compile(b, "docs/python.md", "exec"), ns)
    out = capsys.readouterr().out
    assert out.count("\n") >= 3
