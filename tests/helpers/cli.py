"""Running the command line in-process: ``kinerr.cli.main`` with the output captured."""

from kinerr.cli import main


def run(capsys, *argv):
    """``(exit status, stdout, stderr)`` of ``kinerr ARGV`` (each argument as text)."""
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def fails(capsys, *argv, message):
    """``kinerr ARGV`` exits 2 with one line ``kinerr: error: ...`` holding ``message``, no traceback;
    returns that line."""
    status, out, err = run(capsys, *argv)
    assert status == 2, (out, err)
    assert err.count("\n") == 1, err
    assert err.startswith("kinerr: error: "), err
    assert message in err, err
    assert "Traceback" not in err
    return err
