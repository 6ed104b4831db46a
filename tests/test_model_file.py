"""The identified model file and the identification cache (issue 27, groups 3 and 4): a bad
file is refused when the scenario is loaded, naming the field and the file; a bad cache is
identified again, with one line."""

from __future__ import annotations

import json
import logging

import pytest

from fmil_drake.errors import InputError
from fmil_drake.io.scenario import load_scenario, scenario_from_dict

MODEL = {
    "sensing_profile": "e-series",
    "control_period_s": 0.002,
    "friction": {k: [0.1] * 6 for k in ("viscous", "a", "b", "va", "vb", "offset")},
    "links": {"wrist_2_link": [0.0, 0.0, 0.0, 0.0]},
    "contact": {"stiffness_N_per_m": 4.8e4},
}


def _scenario(folder, model_text, name="model.json", **sensing):
    (folder / name).write_text(model_text)
    lines = ["sensing:", f"  friction_model_file: {name}"]
    lines += [f"  {k}: {v}" for k, v in sensing.items()]
    (folder / "s.yaml").write_text("\n".join(lines) + "\n")
    return folder / "s.yaml"


def test_a_good_file_is_read_from_the_scenarios_folder(tmp_path, monkeypatch):
    path = _scenario(tmp_path, json.dumps(MODEL))
    monkeypatch.chdir(tmp_path.parent)  # not the scenario's folder
    s = load_scenario(path)
    assert s.sensing.friction_model_file == str((tmp_path / "model.json").resolve())


@pytest.mark.parametrize(
    "text, says",
    [
        (json.dumps(MODEL)[:60], "not JSON"),  # truncated
        ("{}", "friction: missing"),
        (
            json.dumps({**MODEL, "friction": {**MODEL["friction"], "va": [0.0] * 6}}),
            "friction.va: the linear zones must be positive",
        ),
        (
            json.dumps({**MODEL, "friction": {**MODEL["friction"], "a": [1.0] * 5}}),
            "friction.a: expected 6 finite numbers",
        ),
        (json.dumps({**MODEL, "links": {"wrist_2_link": "x"}}), "links.wrist_2_link"),
        (
            json.dumps({**MODEL, "sensing_profile": "cb3"}),
            "identified under sensing.profile 'cb3'",
        ),
    ],
)
def test_a_bad_file_is_refused_when_the_scenario_is_loaded(tmp_path, text, says):
    path = _scenario(tmp_path, text)
    with pytest.raises(InputError) as e:
        load_scenario(path)
    message = str(e.value)
    assert "sensing.friction_model_file" in message and "model.json" in message, message
    assert says in message, message


def test_a_corrupt_cache_is_identified_again(tmp_path, monkeypatch, caplog):
    """One truncated cache file made every later run exit 1; now it is named, identified
    again (here: a stand-in for the 7 s identification) and rewritten."""
    from fmil_drake.world import identification as ident

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("FMIL_DRAKE_NO_CACHE", raising=False)
    calls = []
    monkeypatch.setattr(ident, "identify_model", lambda s: calls.append(s) or dict(MODEL))
    s = scenario_from_dict({"sensing": {"profile": "e-series"}})
    cache = ident._disk_cache(ident._identification_key(s.identification_slice()))
    cache.parent.mkdir(parents=True)
    cache.write_text(json.dumps(MODEL)[:50])
    with caplog.at_level(logging.WARNING, logger="fmil_drake"):
        data = ident.identified_model(s.identification_slice())
    assert data == MODEL and len(calls) == 1
    assert json.loads(cache.read_text()) == MODEL  # rewritten, whole
    assert [r.message for r in caplog.records if "identification cache" in r.message]
    assert (
        ident.identified_model(s.identification_slice()) == MODEL and len(calls) == 1
    )  # read back
