"""docs/schema/ holds the current JSON Schema of every file format (`make schema` regenerates it)."""

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.schema import FILE_MODELS

DOCS = Path(__file__).resolve().parents[2] / "docs" / "schema"


@pytest.mark.parametrize("name", sorted(FILE_MODELS))
def test_committed_schema_matches_the_model(name):
    committed = json.loads((DOCS / f"{name}.schema.json").read_text())
    assert committed == FILE_MODELS[name].model_json_schema(), f"run `make schema`: {name} is stale"


def test_schema_command_writes_every_file(tmp_path):
    r = CliRunner().invoke(app, ["schema", "--out", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{n}.schema.json" for n in FILE_MODELS)


@pytest.mark.parametrize("folder", ["runs[exp]", "a[/x]"])
def test_a_path_that_reads_like_markup_is_printed_as_it_is(tmp_path, folder):
    out = tmp_path / folder
    r = CliRunner().invoke(app, ["schema", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert f"wrote {out / 'board.schema.json'}" in r.output.replace("\n", "")


def test_out_that_is_a_file_is_refused_before_writing(tmp_path):
    blocker = tmp_path / "sfile"
    blocker.write_text("x")
    r = CliRunner().invoke(app, ["schema", "--out", str(blocker)])
    assert r.exit_code == 1 and f"--out {blocker}: {blocker} exists and is not a folder" in r.output.replace("\n", "")
    assert blocker.read_text() == "x"
