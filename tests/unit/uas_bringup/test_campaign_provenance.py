"""The held-out protocol: a campaign names the code it ran (commit, dirty files, code hash), a held-out campaign
refuses uncommitted code, draws a seed no one tuned on, and cannot be resumed on other code."""

from __future__ import annotations

import json
import subprocess

import pytest

from uas_bringup import campaign
from uas_bringup import campaign_provenance as prov


def package(tmp_path, name="uas_fake"):
    d = tmp_path / "repo" / "src" / name
    (d / "config").mkdir(parents=True)
    (d / "core.py").write_text("X = 1\n")
    (d / "config" / "gains.yaml").write_text("k: 2\n")
    return d


def git(cwd, *args):
    subprocess.run(["git", "-c", "user.email=t@t", "-c", "user.name=t", *args], cwd=cwd, check=True,
                   capture_output=True)


def test_the_code_hash_follows_sources_and_configuration_only(tmp_path):
    d = package(tmp_path)
    h = prov.code_hash([d])
    (d / "__pycache__").mkdir()
    (d / "__pycache__" / "core.cpython-311.pyc").write_bytes(b"\0")
    (d / "notes.txt").write_text("not code")
    assert prov.code_hash([d]) == h
    (d / "config" / "gains.yaml").write_text("k: 3\n")
    assert prov.code_hash([d]) != h
    assert len(prov.worker_code_hash()) == 64   # the campaign's own packages


def test_commit_and_dirty_files_come_from_git(tmp_path):
    d = package(tmp_path)
    root = tmp_path / "repo"
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "commit", "-qm", "c")
    p = prov.provenance([d])
    assert p.commit_source == "git" and len(p.commit) == 40 and p.clean
    (d / "core.py").write_text("X = 2\n")
    (d / "new.py").write_text("")
    p = prov.provenance([d])
    assert not p.clean and p.dirty == ("src/uas_fake/core.py", "src/uas_fake/new.py")


def test_a_snapshot_names_its_commit_in_provenance_txt(tmp_path):
    d = package(tmp_path)
    (tmp_path / "repo" / "PROVENANCE.txt").write_text("0123abcd" * 5 + "\n")
    p = prov.provenance([d])
    assert p.commit == "0123abcd" * 5 and p.commit_source == "PROVENANCE.txt" and p.clean


def test_outside_git_the_commit_is_unknown_and_not_clean(tmp_path):
    p = prov.provenance([package(tmp_path)])
    assert p.commit is None and not p.clean


def test_held_out_seeds_are_never_development_seeds():
    seeds = {prov.draw_holdout_seed() for _ in range(200)}
    assert min(seeds) >= prov.FIRST_HOLDOUT_SEED and max(seeds) <= prov.SEED_LIMIT and len(seeds) > 190
    assert campaign.DEV_SEED < prov.FIRST_HOLDOUT_SEED


def fake(monkeypatch, dirty=(), code="a" * 64):
    monkeypatch.setattr(prov, "provenance", lambda: prov.Provenance("f" * 40, "git", tuple(dirty), code))


def test_a_held_out_campaign_refuses_a_dirty_tree(monkeypatch, tmp_path, capsys):
    fake(monkeypatch, dirty=["src/uas_controller/uas_controller/agent.py"])
    assert campaign.main(["--holdout", "--runs", "1", "--modes", "no_reach", "--out", str(tmp_path)]) == 2
    assert "agent.py" in capsys.readouterr().err
    assert not (tmp_path / "runs.jsonl").exists() and not (tmp_path / "manifest.json").exists()


@pytest.mark.timeout(240)
def test_a_held_out_campaign_records_its_drawn_seed_and_resumes_only_on_the_same_code(monkeypatch, tmp_path, capsys):
    fake(monkeypatch)
    argv = ["--holdout", "--runs", "1", "--modes", "no_reach", "--duration", "5", "--jobs", "1", "--out", str(tmp_path)]
    assert campaign.main(argv) == 0
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["holdout"] and manifest["seed"] >= prov.FIRST_HOLDOUT_SEED
    assert manifest["seed_source"] == "drawn (held out)" and manifest["provenance"]["code_hash"] == "a" * 64
    rows = [json.loads(x) for x in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert [r["seed"] for r in rows] == [manifest["seed"]]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["holdout"] and summary["seed"] == manifest["seed"]
    assert "held-out seed" in (tmp_path / "summary.md").read_text()
    # resumed with the seed from the manifest: nothing left to run
    assert campaign.main([*argv, "--resume"]) == 0
    assert "0 jobs" in capsys.readouterr().out
    fake(monkeypatch, code="b" * 64)   # the code changed since
    assert campaign.main([*argv, "--resume"]) == 2
    assert "ran code aaaaaaaaaaaa" in capsys.readouterr().err


def test_a_development_campaign_cannot_be_resumed_as_held_out(monkeypatch, tmp_path, capsys):
    fake(monkeypatch)
    (tmp_path / "manifest.json").write_text(json.dumps(
        {"seed": 1, "holdout": False, "seed_source": "given", "provenance": {"code_hash": "a" * 64}}))
    assert campaign.main(["--holdout", "--resume", "--runs", "1", "--modes", "no_reach", "--out", str(tmp_path)]) == 2
    assert "is not held out (seed 1" in capsys.readouterr().err
