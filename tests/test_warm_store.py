"""tests/warm_store.py: a stored warm-up is found only under the key of the very sources and machine that made it."""

from __future__ import annotations

from pathlib import Path

import pytest
from warm_store import store_warm_up, stored, warm_key

ROOTS = ("pkg", "laws")


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "laws").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    (tmp_path / "laws" / "c.toml").write_text("k = 3\n")
    return tmp_path


def test_the_key_is_stable_for_the_same_sources(repo):
    assert warm_key(repo, ROOTS) == warm_key(repo, ROOTS)


@pytest.mark.parametrize(
    "edit",
    [
        lambda r: (r / "pkg" / "a.py").write_text("x = 2\n"),  # a changed helper
        lambda r: (r / "pkg" / "sub" / "b.py").write_text("y = 2\n\n"),  # one byte more
        lambda r: (r / "pkg" / "new.py").write_text(""),  # a new file
        lambda r: (r / "pkg" / "a.py").rename(r / "pkg" / "a2.py"),  # a renamed one
        lambda r: (r / "laws" / "c.toml").unlink(),  # a removed one
    ],
    ids=["changed", "longer", "added", "renamed", "removed"],
)
def test_any_edit_of_a_source_is_another_key(repo, edit):
    before = warm_key(repo, ROOTS)
    edit(repo)
    assert warm_key(repo, ROOTS) != before


def test_a_numba_setting_is_another_key_but_the_cache_folder_is_not(repo, monkeypatch):
    before = warm_key(repo, ROOTS)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "/elsewhere")
    assert warm_key(repo, ROOTS) == before
    monkeypatch.setenv("NUMBA_OPT", "2")
    assert warm_key(repo, ROOTS) != before


def test_only_a_completed_warm_up_is_stored_and_found(tmp_path):
    store = tmp_path / "store"
    failed, ok = tmp_path / "failed", tmp_path / "ok"
    for folder, rc in ((failed, "1"), (ok, "0")):
        (folder / "cache").mkdir(parents=True)
        (folder / "cache" / "k.nbi").write_bytes(b"index")
        (folder / "done").write_text(rc)
    assert store_warm_up(failed, "bad", store) is None and not (store / "bad").exists()
    assert stored("good", store) is None
    kept = store_warm_up(ok, "good", store)
    assert kept == store / "good" and stored("good", store) == kept
    assert (kept / "cache" / "k.nbi").read_bytes() == b"index"
