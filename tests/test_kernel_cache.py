"""numba's disk cache is keyed to every kernel source, not only to each kernel's own file (acnfc.kernels.jit).

A kernel compiles in its callees' code and other modules' constants; numba's own key (the kernel's file) kept the
baselines' kernel with fused.py's old work layout after fused.py changed. The folder's name carries a digest of
every kernel source, so a changed source is a new folder.
"""

from __future__ import annotations

import types

from acnfc.kernels import aot, jit


def _chosen(monkeypatch, tmp_path, digests: dict[str, int]) -> str | None:
    fake = types.SimpleNamespace(config=types.SimpleNamespace(CACHE_DIR=None))
    monkeypatch.setattr(jit, "_cache_set", False)
    monkeypatch.setattr(jit, "__file__", str(tmp_path / "jit.py"))
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(aot, "source_digest", lambda package: digests[package])
    jit._use_source_keyed_cache(fake)
    return fake.config.CACHE_DIR


def test_the_cache_folder_changes_with_any_kernel_source(monkeypatch, tmp_path):
    first = _chosen(monkeypatch, tmp_path, {"acnfc": 1, "sims": 2})
    assert first == str(tmp_path / "__pycache__" / f"numba-{1:016x}{2:016x}")
    assert (tmp_path / "__pycache__" / f"numba-{1:016x}{2:016x}").is_dir()
    assert _chosen(monkeypatch, tmp_path, {"acnfc": 1, "sims": 2}) == first  # the same sources: the same cache
    assert _chosen(monkeypatch, tmp_path, {"acnfc": 3, "sims": 2}) != first  # fused.py edited, say
    assert _chosen(monkeypatch, tmp_path, {"acnfc": 1, "sims": 4}) != first


def test_a_users_cache_folder_and_a_read_only_install_keep_numbas_own_choice(monkeypatch, tmp_path):
    fake = types.SimpleNamespace(config=types.SimpleNamespace(CACHE_DIR="numba's"))
    monkeypatch.setattr(jit, "_cache_set", False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    jit._use_source_keyed_cache(fake)
    assert fake.config.CACHE_DIR == "numba's"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setattr(jit, "_cache_set", False)
    blocked = tmp_path / "file"
    blocked.write_text("")
    monkeypatch.setattr(jit, "__file__", str(blocked / "jit.py"))  # __pycache__ under a file: cannot be made
    jit._use_source_keyed_cache(fake)
    assert fake.config.CACHE_DIR == "numba's"
