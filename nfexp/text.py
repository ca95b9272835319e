"""Text that came from outside (a file, an FMU, an exception) made safe to print; imports nothing,
so the command line can use it before it loads anything heavy."""
from __future__ import annotations


def escape(text: str) -> str:
    """Control characters as visible escapes (\\x1b ...): a file cannot write to the terminal."""
    return "".join(ch if (ch >= " " and not "\x7f" <= ch <= "\x9f") else f"\\x{ord(ch):02x}" for ch in text)
