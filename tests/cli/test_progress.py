"""Progress on stderr: a bar on a terminal, a line per tenth elsewhere, nothing when quiet (progress.py)."""

import io

from vlcpose.cli.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _report(stream, quiet=False, total=95):
    with Progress("reading", quiet=quiet, stream=stream) as progress:
        for done in range(1, total + 1):
            progress(done, total)
    return stream.getvalue()


def test_off_a_terminal_a_line_per_tenth():
    lines = _report(io.StringIO()).splitlines()
    assert (
        len(lines) == 10 and lines[0] == "reading: 10/95 frames (10%)" and lines[-1] == "reading: 95/95 frames (100%)"
    )


def test_on_a_terminal_one_line_redrawn():
    text = _report(Terminal())
    assert text.count("\n") == 1 and text.count("\r") > 1 and "95/95" in text.splitlines()[-1].split("\r")[-1]


def test_quiet_is_silent():
    assert _report(io.StringIO(), quiet=True) == "" and _report(Terminal(), quiet=True) == ""
