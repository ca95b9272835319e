"""Generated parts of the README: the config reference and the results-file reference.

``python -m nfexp.docs`` rewrites the blocks between the markers in README.md; a test checks
that the README carries exactly what the code generates, so the reference stays true.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from .config import schema_markdown
from .layout import signals_markdown

BLOCKS = {"config-reference": schema_markdown, "signals-reference": signals_markdown}


def render(text: str) -> str:
    """README text with every generated block replaced by the current output."""
    for name, fn in BLOCKS.items():
        pat = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pat.search(text):
            raise ValueError(f"README has no {name} markers")
        text = pat.sub(lambda m: m.group(1) + fn() + m.group(2), text)
    return text


def main(path: str = "README.md") -> int:
    p = Path(path)
    new = render(p.read_text())
    p.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
