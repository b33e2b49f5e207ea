"""Config resolution: presets, files, dotted overrides, errors naming the key path."""

from __future__ import annotations

import pytest

from t2r.config import Config, available_presets, config_to_flat, load_config, parse_override
from t2r.errors import InputError


def test_defaults_validate():
    cfg = load_config()
    assert isinstance(cfg, Config)
    assert cfg.text2mesh.provider == "procedural"
    assert cfg.geometry.target_volume_cm3 == 6300.0
    assert cfg.preset == []


def test_required_presets_exist():
    presets = available_presets()
    for name in ("smoke", "quick", "paper", "general", "velocity", "energy"):
        assert name in presets, name
        load_config([name])  # every preset validates on its own


def test_presets_apply_in_order_and_overrides_win():
    cfg = load_config(["paper", "velocity"], overrides=["ppo.lr=3e-4", "ppo.hidden=[32, 16]"])
    assert cfg.preset == ["paper", "velocity"]
    assert cfg.ppo.lr == pytest.approx(3e-4)
    assert cfg.ppo.hidden == [32, 16]
    assert cfg.preference.name == "velocity" and cfg.preference.w_velocity == 20.0
    assert cfg.evolution.population == 100
    smoke = load_config(["paper", "smoke"])
    assert smoke.evolution.population == 4  # later preset wins


def test_paper_preset_matches_the_paper():
    cfg = load_config(["paper"])
    assert cfg.sim.n_envs * cfg.ppo.steps_per_env * 250 == cfg.ppo.total_frames == 24_576_000
    assert cfg.ppo.hidden == [512, 256, 128]
    assert (cfg.ppo.gamma, cfg.ppo.lmbda, cfg.ppo.clip_epsilon) == (0.99, 0.95, 0.2)
    assert cfg.ppo.kl_target == 0.008 and cfg.ppo.critic_coeff == 2.0


def test_config_file(tmp_path):
    f = tmp_path / "exp.yaml"
    f.write_text("preset: [quick]\ntext2mesh:\n  candidates: 7\n")
    cfg = load_config(["energy"], f, ["text2mesh.seed=5"])
    assert cfg.text2mesh.candidates == 7 and cfg.text2mesh.seed == 5
    assert cfg.preset == ["energy", "quick"]


@pytest.mark.parametrize(
    "override, fragment",
    [
        ("ppo.bogus=1", "unknown config key 'ppo.bogus'"),
        ("nosuchsection.x=1", "unknown config key 'nosuchsection'"),
        ("ppo.lr=-1", "bad value for 'ppo.lr'"),
        ("text2mesh.candidates=lots", "bad value for 'text2mesh.candidates'"),
        ("text2mesh.procedural.resolution=4", "bad value for 'text2mesh.procedural.resolution'"),
        ("noequals", "expected KEY=VALUE"),
        ("a..b=1", "empty key path"),
    ],
)
def test_bad_overrides_name_the_key(override, fragment):
    with pytest.raises(InputError) as exc:
        load_config(overrides=[override])
    assert fragment in str(exc.value)


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_config(config_file=tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(InputError, match="not valid YAML"):
        load_config(config_file=bad)
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("42\n")
    with pytest.raises(InputError, match="must be a mapping"):
        load_config(config_file=scalar)
    with pytest.raises(InputError, match="unknown preset"):
        load_config(["nope"])


def test_parse_override_types():
    assert parse_override("a.b=1") == {"a": {"b": 1}}
    assert parse_override("a=1e-3") == {"a": 1e-3}
    assert parse_override("a=true") == {"a": True}
    assert parse_override("a=[1, 2]") == {"a": [1, 2]}
    assert parse_override("a=hello world") == {"a": "hello world"}


def test_flatten_roundtrip_keys():
    flat = config_to_flat(load_config(["quick"]))
    assert flat["ppo.lr"] == 1e-5 and flat["ppo.lr_schedule"] == "fixed"
    assert flat["text2mesh.procedural.resolution"] == 96
    assert all(not isinstance(v, dict) for v in flat.values())
