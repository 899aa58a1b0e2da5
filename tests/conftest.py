import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture
def kernel_cache(tmp_path_factory, monkeypatch):
    """One private folder of compiled kernels for the whole test session (so
    each model compiles once), and no thread count from the environment."""
    folder = tmp_path_factory.getbasetemp() / "kinerr-kernel-cache"
    folder.mkdir(mode=0o700, exist_ok=True)
    monkeypatch.setenv("KINERR_CACHE_DIR", str(folder))
    monkeypatch.delenv("KINERR_THREADS", raising=False)
    return folder
