"""The core package imports and runs without codac; the interval module says how to get it."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def test_core_runs_without_codac():
    code = textwrap.dedent(
        """
        import sys
        sys.modules["codac"] = None  # any `import codac` now raises ImportError
        import securezone, securezone.cli, securezone.grid, securezone.world
        import securezone.interval as iv
        from securezone.errors import InputError
        assert not iv.have_codac()
        for call in (lambda: iv.sep_world(None), lambda: iv.Disk().separator([0.0, 0.0], 1.0)):
            try:
                call()
            except InputError as e:
                if "pip install 'securezone[interval]'" not in str(e) and "world" not in str(e):
                    raise
            else:
                raise SystemExit("no error")
        try:
            iv.Disk().separator([0.0, 0.0], 1.0)
        except ImportError as e:
            assert "pip install 'securezone[interval]'" in str(e)
        print("ok")
        """
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("ok")
