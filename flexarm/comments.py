"""Text from an input (a file name, a URDF joint name) written into a comment of an output.

A comment ends at a line break, and a C comment at `*/`: a name carrying either (XML keeps
`&#10;` a newline; a file name may hold one) would write its own lines into an arm file or a
generated source. Every character that is not printable is escaped, `*/` is broken, so the
text stays inside the one comment line it was meant for.
"""
from __future__ import annotations


def comment_safe(text) -> str:
    """`text` as one line of printable characters (others as \\n, \\x.., \\u....)."""
    out = []
    for ch in str(text):
        if ch.isprintable():
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii"))
    return "".join(out).replace("*/", "*\\/")
