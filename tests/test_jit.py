"""Where the compiled kernels are cached: keyed by the compiled sources, old versions removed."""

from solver import _jit


def test_stale_kernel_directories_are_removed_and_the_current_kept(tmp_path):
    # (directories are removed once unused for STALE_AGE; min_age=-1 makes every one old)
    for name in ("numba-aaaaaaaaaaaa", "numba-bbbbbbbbbbbb", "other"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "kernel.nbi").write_text("x")
    _jit._remove_stale(tmp_path, "numba-bbbbbbbbbbbb")  # all fresh: a running process may use them
    assert len(list(tmp_path.iterdir())) == 3
    _jit._remove_stale(tmp_path, "numba-bbbbbbbbbbbb", min_age=-1.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["numba-bbbbbbbbbbbb", "other"]
    assert (tmp_path / "numba-bbbbbbbbbbbb" / "kernel.nbi").exists()


def test_the_cache_directory_follows_every_compiled_source(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    here = _jit.Path(_jit.__file__).resolve().parent
    assert all((here / name).exists() for name in _jit.COMPILED_MODULES)
    first = _jit.configure_cache()
    assert first is not None and _jit.Path(first).name.startswith("numba-")
    assert _jit.configure_cache() == first  # the same sources, the same directory
