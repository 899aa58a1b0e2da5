"""LaTeX that kinerr writes, compiled by pdflatex (texlive-latex-base, installed by CI)."""

import os
import shutil
import subprocess

import pytest


def pdflatex():
    """The TeX engine (texlive-latex-base, installed by CI): skipped only outside CI."""
    engine = shutil.which("pdflatex")
    if engine is None:
        if os.environ.get("CI"):
            pytest.fail("pdflatex is missing (APT package texlive-latex-base) and CI is set")
        pytest.skip("pdflatex is not installed")
    return engine


def compile_latex(tmp_path, text: str, name: str = "doc"):
    """Compile ``text`` as ``tmp_path/name.tex``; fails unless a PDF comes out; pdflatex's log."""
    source = tmp_path / f"{name}.tex"
    source.write_text(text, encoding="utf-8")
    done = subprocess.run(
        [pdflatex(), "-interaction=nonstopmode", "-halt-on-error", source.name],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout[-3000:]
    assert (tmp_path / f"{name}.pdf").stat().st_size > 1000
    return done.stdout
