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
        import securezone, securezone.cli, securezone.world.grid, securezone.world.sea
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
        # the command says what to install, on one line, with exit status 2
        import contextlib, io, pathlib, tempfile
        from securezone.cli import main
        with tempfile.TemporaryDirectory() as tmp:
            tracks = pathlib.Path(tmp) / "t.csv"
            tracks.write_text("t,robot,x,y\\n0,a,5,5\\n")
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                rc = main(["static", str(tracks), "--at", "0", "--range", "2",
                           "--bbox", "0,0,10,10",
                           "--out", str(pathlib.Path(tmp) / "out")])
            assert rc == 2, rc
            assert "pip install 'securezone[interval]'" in err.getvalue(), err.getvalue()
            assert not (pathlib.Path(tmp) / "out").exists()
        print("ok")
        """
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("ok")
