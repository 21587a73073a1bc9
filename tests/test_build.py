"""Where the runtime library is built, and that it is rebuilt when a source changes."""

from pathlib import Path

from sbr_codegen.runtime import build


def test_builds_beside_the_sources_when_writable(monkeypatch):
    monkeypatch.delenv("SBR_CODEGEN_CACHE", raising=False)
    assert build.build_dir() == build.generated_dir() / "build"


def test_builds_into_the_user_cache_when_the_install_folder_is_read_only(monkeypatch, tmp_path):
    monkeypatch.delenv("SBR_CODEGEN_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(build, "_writable", lambda folder: False)
    assert build.build_dir() == tmp_path / "sbr-codegen"
    monkeypatch.setenv("SBR_CODEGEN_CACHE", str(tmp_path / "mine"))
    assert build.build_dir() == tmp_path / "mine"


def test_library_name_follows_every_source(tmp_path):
    gen = tmp_path / "generated"
    gen.mkdir()
    for src in build.generated_dir().iterdir():
        if src.suffix in (".c", ".h"):
            (gen / src.name).write_bytes(src.read_bytes())
    cfg = build.BuildConfig(gen, build.default_config().runtime_c)
    before = cfg.digest()
    header = gen / "sbr_paper.h"
    header.write_text(header.read_text() + "\n")
    assert cfg.digest() != before  # a header edit rebuilds too
    assert [p.name for p in cfg.sources()][-1] == "rollout.c"
    assert all(isinstance(p, Path) for p in cfg.sources())
