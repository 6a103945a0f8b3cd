"""Progress reports: a line every few seconds when stderr is not a terminal."""

from __future__ import annotations

import io

from securezone.progress import Progress


def test_lines_when_not_a_terminal():
    buf = io.StringIO()
    p = Progress(10, "mission", None, stream=buf, every_s=0.0)
    p.set_postfix_str("secured 12.5%")
    p.update(3)
    p.close()
    line = buf.getvalue().strip().splitlines()[-1]
    assert line.startswith("mission: 3/10 steps (30%)") and line.endswith("secured 12.5%")


def test_silent_when_disabled_and_quiet_between_lines():
    buf = io.StringIO()
    Progress(10, "x", False, stream=buf, every_s=0.0).update(5)
    assert buf.getvalue() == ""
    slow = Progress(10, "x", None, stream=buf, every_s=3600.0)
    slow.update(5)  # the first line comes after every_s
    assert buf.getvalue() == ""
