"""Output files (`boomerang_jax.outputs`): checked before the work, written atomically
(a failed write leaves the old file whole and no partial file behind), and written
elsewhere, with a message, when the target fails at the end. Designs a command derives
are written in their source file's units, under a new name, saying where they came
from."""

import os

import jax
import numpy as np
import pytest

import boomerang_jax as bj
from boomerang_jax import outputs
from boomerang_jax.design_io import derived_design_header, design_to_toml, design_units
from boomerang_jax.plotting import save_figure, subplots


def test_output_checks_create_nothing_and_refuse_in_one_line(tmp_path):
    folder = tmp_path / "new" / "deeper"
    assert outputs.check_folder(folder, "--out") == folder and not (tmp_path / "new").exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(bj.DesignError, match=r"^--out .*file: is a file; give a folder$"):
        outputs.check_folder(tmp_path / "file", "--out")
    with pytest.raises(bj.DesignError, match="is a folder; give a file path$"):
        outputs.check_file(tmp_path, "--plot")
    with pytest.raises(bj.DesignError, match="is in a folder that does not exist$"):
        outputs.check_file(folder / "f.png", "--plot")
    with pytest.raises(bj.DesignError, match=r"the file type '\.gif' is not one of \.png"):
        outputs.check_file(tmp_path / "f.gif", "--plot", (".png",))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # no probe file left


def _failing_replace(monkeypatch):
    def refuse(source, target):
        raise OSError(28, "No space left on device", str(target))

    monkeypatch.setattr(os, "replace", refuse)


def test_a_failed_write_leaves_the_old_file_whole(tmp_path, monkeypatch):
    text_file, figure_file = tmp_path / "a.json", tmp_path / "a.png"
    outputs.atomic_write_text(text_file, "old")
    fig, ax = subplots()
    ax.plot([0, 1])
    save_figure(fig, figure_file)
    figure = figure_file.read_bytes()
    _failing_replace(monkeypatch)
    with pytest.raises(OSError, match="No space left"):
        outputs.atomic_write_text(text_file, "new")
    fig, ax = subplots()
    ax.plot([1, 0])
    with pytest.raises(OSError, match="No space left"):
        save_figure(fig, figure_file)
    assert text_file.read_text() == "old" and figure_file.read_bytes() == figure
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.png"]


def test_writing_falls_back_to_a_new_folder_and_says_where(tmp_path, capsys):
    target = tmp_path / "results"
    calls = []

    def write(place):
        folder = place(target)
        calls.append(folder)
        if folder == target:
            raise PermissionError(13, "Permission denied", str(target / "a.txt"))
        return outputs.atomic_write_text(folder / "a.txt", "result")

    written = outputs.write_or_fall_back(write, "simulate")
    err = capsys.readouterr().err
    assert len(calls) == 2 and written.read_text() == "result"
    assert written.parent.name == "results" and written.parent != target
    assert f"writing them to {written.parent.parent} instead" in err
    assert "Permission denied" in err and err.startswith("boomerang simulate: warning: ")


@pytest.mark.parametrize("name", bj.builtin_designs())
def test_a_derived_design_is_written_in_its_source_files_units(tmp_path, name):
    design = bj.load_design(name)
    units = design_units(name)
    header = derived_design_header("boomerang optimize --study redesign", design, units)
    text = design_to_toml(design, **header)
    path = tmp_path / "derived.toml"
    path.write_text(text)
    again = bj.load_design(path)
    # Exactly the same numbers, read back from the source file's units.
    for a, b in zip(jax.tree_util.tree_leaves(design), jax.tree_util.tree_leaves(again),
                    strict=True):  # fmt: skip
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert again.name == f"{design.name.split(' (')[0]}-redesign"
    assert text.startswith("# Written by `boomerang optimize --study redesign`")
    for dimension, unit in units.items():
        assert f'{dimension} = "{unit}"' in text
    if units["length"] == "in":  # the V's 12 in arms are written as 12, not 0.3048 m
        assert "\nspan = 12.0\n" in text


def test_unknown_units_are_refused(vassberg):
    with pytest.raises(bj.DesignError, match="units.length = 'furlong'; allowed: m, cm"):
        design_to_toml(vassberg, units={"length": "furlong"})
