"""Demonstration files: exact round trip, and clear errors for bad files."""

import dataclasses
import re

import numpy as np
import pytest

from fmil_drake.errors import InputError
from fmil_drake.io.demonstrations import Demonstration, load_demonstration, save_demonstration


def fake(T=200, **over):
    rng = np.random.default_rng(0)
    t = np.arange(T) * 1e-3
    f = {n: rng.normal(size=(T, 6)) for n in ("q", "v", "tau_applied", "tau_ext_estimate")}
    f |= {
        n: rng.normal(size=(T, 3))
        for n in ("tip_position", "tip_axis", "force_estimate", "force_filtered", "true_force")
    }
    f |= {
        n: rng.normal(size=T) for n in ("pressing_force", "force_command", "true_pressing_force")
    }
    data = dict(
        shape="GShape",
        recording=2,
        t=t,
        in_contact=np.ones(T, bool),
        board_center=np.array([0.45, 0.1, 0.45]),
        board_normal=np.array([-1.0, 0, 0]),
        **f,
    )
    data.update(over)
    return data


def test_round_trip_is_exact(tmp_path):
    d = Demonstration(**fake())
    path = save_demonstration(d, tmp_path / "demo.npz")
    e = load_demonstration(path)
    for f in dataclasses.fields(d):
        a, b = getattr(d, f.name), getattr(e, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "over, message",
    [
        ({"q": np.full((200, 6), np.nan)}, "field 'q' contains NaN"),
        ({"v": np.zeros((200, 5))}, "field 'v' has shape (200, 5), expected (200, 6)"),
        ({"t": np.r_[np.arange(100) * 1e-3, np.arange(100) * 1e-3]}, "not strictly increasing"),
        ({"t": np.arange(10) * 1e-3}, "too few samples"),
        ({"board_normal": np.zeros(2)}, "board_normal"),
    ],
)
def test_bad_contents_are_rejected(tmp_path, over, message):
    data = fake()
    data.update(over)
    if len(data["t"]) != 200:  # keep the other fields consistent
        T = len(data["t"])
        data = fake(T, t=data["t"])
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Demonstration(**data)
    # ... and the same checks run on load, naming the file.
    arrays = {k: np.asarray(v) for k, v in data.items()}
    path = tmp_path / "bad.npz"
    np.savez(path, format_version=1, **arrays)
    with pytest.raises(InputError, match=str(path)):
        load_demonstration(path)


def test_wrong_version_missing_field_garbage_and_missing_file(tmp_path):
    arrays = {k: np.asarray(v) for k, v in fake().items()}
    np.savez(tmp_path / "v9.npz", format_version=9, **arrays)
    with pytest.raises(InputError, match="format version 9"):
        load_demonstration(tmp_path / "v9.npz")
    del arrays["tip_axis"]
    np.savez(tmp_path / "missing.npz", format_version=1, **arrays)
    with pytest.raises(InputError, match="missing field 'tip_axis'"):
        load_demonstration(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file")
    with pytest.raises(InputError, match="not an .npz file"):
        load_demonstration(tmp_path / "junk.npz")
    with pytest.raises(InputError, match="not found"):
        load_demonstration(tmp_path / "nope.npz")


def test_text_file_renamed_npz_names_the_file(tmp_path):
    path = tmp_path / "notes.npz"
    path.write_text("q: [1, 2, 3]\n")
    with pytest.raises(InputError) as e:
        load_demonstration(path)
    assert str(e.value) == (
        f"{path}: not an .npz file (a demonstration is written by `fmil-drake demonstrate`)"
    )
    assert "pickle" not in str(e.value)


def test_npy_file_is_not_an_npz(tmp_path):
    path = tmp_path / "array.npz"
    with open(path, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(InputError, match=f"^{re.escape(str(path))}: not an .npz file"):
        load_demonstration(path)


def test_damaged_archive_names_the_file(tmp_path):
    good = save_demonstration(Demonstration(**fake()), tmp_path / "good.npz")
    path = tmp_path / "truncated.npz"
    path.write_bytes(good.read_bytes()[:300])
    with pytest.raises(
        InputError, match=f"^{re.escape(str(path))}: not a readable .npz demonstration file"
    ):
        load_demonstration(path)


def test_folder_is_not_a_demonstration(tmp_path):
    path = tmp_path / "dir.npz"
    path.mkdir()
    with pytest.raises(InputError, match=f"^{re.escape(str(path))}: is a folder"):
        load_demonstration(path)


@pytest.mark.parametrize(
    "over, message",
    [
        ({"q": np.full((200, 6), "x")}, "field 'q' must hold numbers"),
        ({"recording": np.arange(3)}, "field 'recording' must be one integer"),
        ({"shape": np.array(["a", "b"])}, "field 'shape' must be one string"),
        ({"format_version": np.array("one")}, "unsupported demonstration format version 'one'"),
    ],
)
def test_malformed_fields_name_the_file_and_field(tmp_path, over, message):
    arrays = {"format_version": np.int64(1)} | {k: np.asarray(v) for k, v in fake().items()}
    arrays.update(over)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(InputError) as e:
        load_demonstration(path)
    assert str(e.value).startswith(f"{path}: ") and message in str(e.value)
