"""Schema versions: files of every earlier version load through the upgrade table (jsondoc.UPGRADES)."""

from __future__ import annotations

import json

import pytest

from sakuga_render import jsondoc, shot
from sakuga_render.errors import SchemaError
from sakuga_render.shot import load_shot

from rigkit import mini_character


def _set_version(path, version, **extra):
    doc = json.loads(path.read_text())
    doc.update(version=version, **extra)
    path.write_text(json.dumps(doc))


def test_version_1_files_load(tmp_path):
    _, _, shot_path = mini_character(tmp_path)
    assert json.loads(shot_path.read_text())["version"] == 1
    assert load_shot(shot_path).name == "mini"


def test_an_older_version_loads_through_its_upgrade(tmp_path, monkeypatch):
    """Version 2 of the shot format renamed ``title`` to ``name``: a version-1 file still loads."""
    _, _, shot_path = mini_character(tmp_path)
    doc = json.loads(shot_path.read_text())
    doc["title"] = doc.pop("name")
    shot_path.write_text(json.dumps(doc))
    seen = []

    def v1_to_v2(old):
        seen.append(dict(old))
        new = {k: v for k, v in old.items() if k != "title"}
        return {**new, "name": old["title"], "version": 2}

    monkeypatch.setattr(shot, "SHOT_VERSION", 2)
    monkeypatch.setitem(jsondoc.UPGRADES, shot.SHOT_SCHEMA, {1: v1_to_v2})
    assert load_shot(shot_path).name == "mini"
    assert seen and seen[0]["title"] == "mini"
    # a version-2 file is read as it is
    _set_version(shot_path, 2)
    with pytest.raises(SchemaError, match=r"unknown field 'title'"):
        load_shot(shot_path)


def test_versions_without_an_upgrade_are_refused(tmp_path, monkeypatch):
    _, _, shot_path = mini_character(tmp_path)
    _set_version(shot_path, 2)
    with pytest.raises(SchemaError) as err:
        load_shot(shot_path)
    assert str(err.value).endswith("version is 2, this sakuga_render reads version 1; a newer "
                                   "sakuga_render wrote it: upgrade sakuga_render")
    _set_version(shot_path, 0)
    with pytest.raises(SchemaError, match=r"version is 0, this sakuga_render reads version 1$"):
        load_shot(shot_path)
    monkeypatch.setattr(shot, "SHOT_VERSION", 3)
    monkeypatch.setitem(jsondoc.UPGRADES, shot.SHOT_SCHEMA, {2: lambda d: {**d, "version": 3}})
    _set_version(shot_path, 1)  # no step from 1 to 2
    with pytest.raises(SchemaError, match=r"version is 1, this sakuga_render reads versions 2 to 3$"):
        load_shot(shot_path)
