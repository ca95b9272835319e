"""Generated parts of the manual: the config reference and the results-file reference.

``python -m nfexp.docs`` rewrites the blocks between the markers in the manual's pages
(``docs/config.md``, ``docs/runs.md``: the signals and the metrics); a test checks that each page carries exactly what the code
generates, so the reference stays true.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

from .config import schema_markdown
from .layout import signals_markdown
from .metricdefs import metrics_markdown

BLOCKS = {"config-reference": schema_markdown, "signals-reference": signals_markdown,
          "metrics-reference": metrics_markdown}
PAGES = {"docs/config.md": ("config-reference",), "docs/runs.md": ("signals-reference", "metrics-reference")}


def render(text: str, names: tuple[str, ...] | None = None) -> str:
    """Page text with each generated block named (default: every block) replaced by the current output."""
    for name in names or tuple(BLOCKS):
        fn = BLOCKS[name]
        pat = re.compile(rf"(<!-- {name}:start -->\n).*?(<!-- {name}:end -->)", re.S)
        if not pat.search(text):
            raise ValueError(f"the page has no {name} markers")
        text = pat.sub(lambda m: m.group(1) + fn() + m.group(2), text)
    return text


def main(root: str = ".") -> int:
    """Rewrite the generated blocks of every page under the repository root ``root``."""
    for page, names in PAGES.items():
        p = Path(root) / page
        new = render(p.read_text(), names)
        if new != p.read_text():
            p.write_text(new)
            print(f"{page}: updated")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
