"""The committed generated code is exactly what the .proto files produce."""

from pathlib import Path

from shared_proto import codegen


def test_committed_generated_code_is_not_stale(tmp_path: Path) -> None:
    written = codegen.generate(tmp_path)
    committed_dir = codegen.DEFAULT_OUT_DIR
    committed = sorted(
        path.relative_to(committed_dir)
        for path in (committed_dir / "rendezvous").rglob("*")
        if path.is_file() and "__pycache__" not in path.parts
    )
    assert committed == written, "generated files added or removed: run `make proto`"
    stale = [str(path) for path in written if (tmp_path / path).read_bytes() != (committed_dir / path).read_bytes()]
    assert not stale, f"stale generated code, run `make proto`: {stale}"


def test_every_proto_file_is_in_package_rendezvous_v1() -> None:
    for relative in codegen.proto_files():
        text = (codegen.PROTO_DIR / relative).read_text()
        assert "package rendezvous.v1;" in text, relative
        assert relative.parts[:2] == ("rendezvous", "v1"), relative


def test_generated_modules_are_marked() -> None:
    for path in (codegen.DEFAULT_OUT_DIR / "rendezvous").rglob("*.py"):
        head = path.read_text().splitlines()[:3]
        assert any("DO NOT EDIT" in line for line in head), path
