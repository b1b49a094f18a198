"""Per-role model settings: model families, model files, the paper's preset, overrides,
and the one-line errors for settings a model would refuse."""

from __future__ import annotations

import pytest

from navprobe.cli.model_options import resolve_backend
from navprobe.reasoning.config import RoleConfig
from navprobe.reasoning.model_families import check_request_settings, family_of
from navprobe.reasoning.model_settings import ModelOverrides, backend_config
from navprobe.reasoning.roles import ROLES

NONE = ModelOverrides()


@pytest.mark.parametrize(("model", "family"), [
    ("gpt-5.5", "gpt-5.2+"), ("gpt-5.2", "gpt-5.2+"), ("gpt-5.1", "gpt-5.1"),
    ("gpt-5", "gpt-5"), ("gpt-5-mini", "gpt-5"), ("gpt-5-nano", "gpt-5"),
    ("gpt-5-pro", "gpt-5-pro"), ("o3", "o-series"), ("o4-mini", "o-series"),
    ("gpt-4o", "gpt-4o"), ("gpt-4o-mini", "gpt-4o"), ("gpt-4.1-mini", "gpt-4.1"),
    ("openai/gpt-5", "gpt-5"), ("Qwen/Qwen2.5-VL-7B-Instruct", "other"),
    ("llama3.2-vision:11b", "other"), ("gpt-oss-20b", "other"),
])  # fmt: skip
def test_model_families(model, family):
    assert family_of(model).name == family


@pytest.mark.parametrize(("model", "effort", "temperature", "refused"), [
    ("gpt-5.5", "xhigh", None, False), ("gpt-5.5", "minimal", None, True),
    ("gpt-5", "minimal", None, False), ("gpt-5", "xhigh", None, True),
    ("gpt-5", "none", None, True), ("gpt-5.1", "none", None, False),
    ("gpt-5-pro", "medium", None, True), ("o3", "minimal", None, True),
    ("gpt-4o", "low", None, True), ("gpt-4o", None, 0.2, False),
    ("gpt-5", None, 0.2, True), ("Qwen/Qwen2.5-VL-7B-Instruct", "xhigh", 0.2, False),
])  # fmt: skip
def test_settings_a_model_would_refuse(model, effort, temperature, refused):
    assert (check_request_settings(model, effort, temperature) is not None) == refused


def test_a_role_config_refuses_them_in_one_line():
    with pytest.raises(ValueError, match="gpt-5 takes reasoning effort minimal, low, medium"):
        RoleConfig(model="gpt-5", reasoning_effort="xhigh")


def test_the_papers_run():
    config = backend_config("paper", NONE)
    roles = config.roles
    assert set(roles) == set(ROLES) and {r.model for r in roles.values()} == {"gpt-5.5"}
    tokens = {k: r.max_tokens for k, r in roles.items()}
    assert tokens == {"executive": 8192, "skill_policy": 8192, "grounder": 4096,
                      "initial_agenda": 4096, "ekm": 2048, "place_memory": 2048,
                      "landmark_categories": 1024}  # fmt: skip
    efforts = {k: r.reasoning_effort for k, r in roles.items()}
    assert efforts.pop("executive") == efforts.pop("skill_policy") == "xhigh"
    assert set(efforts.values()) == {"medium"}
    assert {r.timeout_s for r in roles.values()} == {120.0}
    assert config.structured == "auto" and config.token_param == "auto"


def test_flags_override_the_file_for_every_role():
    config = backend_config("paper", ModelOverrides(max_tokens=3000, base_url="http://h:1/v1"))
    assert {r.max_tokens for r in config.roles.values()} == {3000}
    assert config.base_url == "http://h:1/v1"


def test_another_model_must_take_the_files_efforts():
    with pytest.raises(ValueError, match=r"role 'executive'.*gpt-5 takes reasoning effort"):
        backend_config("paper", ModelOverrides(model="gpt-5"))
    config = backend_config("paper", ModelOverrides(model="gpt-5", reasoning_effort="high"))
    assert {r.reasoning_effort for r in config.roles.values()} == {"high"}


def test_a_model_file(tmp_path):
    path = tmp_path / "models.yaml"
    path.write_text(
        "base_url: http://127.0.0.1:8000/v1\ndefaults: {model: Qwen/Qwen2.5-VL-7B, "
        "max_tokens: 1500}\nroles:\n  grounder: {model: small/vl, image_detail: low}\n"
    )
    config = backend_config(path, NONE)
    assert config.role("executive").model == "Qwen/Qwen2.5-VL-7B"
    assert config.role("grounder").model == "small/vl"
    assert config.role("grounder").image_detail == "low"
    assert config.role("grounder").max_tokens == 1500


@pytest.mark.parametrize(("text", "message"), [
    ("roles:\n  planner: {model: m}\n", "unknown roles \\['planner'\\]"),
    ("defaults: {model: m, colour: red}\n", "colour: Extra inputs"),
    ("defaults: {model: m}\nstructured: maybe\n", "structured"),
    ("defaults: [1, 2]\n", "'defaults' must be a mapping"),
    ("- a\n- b\n", "expected a mapping"),
    ("defaults: {model: m\n", "not a readable YAML file"),
    ("roles:\n  executive: {model: m}\n", "role 'initial_agenda' has no model"),
])  # fmt: skip
def test_bad_model_files_are_one_line_errors(tmp_path, text, message):
    path = tmp_path / "models.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        backend_config(path, NONE)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_no_model_is_an_error_not_a_default():
    with pytest.raises(ValueError, match="has no model; name one with --model"):
        resolve_backend("openai", None, NONE)


def test_model_flags_for_an_offline_reasoner_are_an_error():
    with pytest.raises(ValueError, match="--model only apply to --reasoner openai"):
        resolve_backend("scripted", None, ModelOverrides(model="gpt-5.5"))
    assert resolve_backend("scripted", None, NONE) is None


def test_an_unknown_preset_names_the_known_ones():
    with pytest.raises(ValueError, match="neither a file nor a preset \\(paper\\)"):
        backend_config("papers", NONE)


def test_a_model_alone_gets_the_papers_limits_and_the_efforts_its_family_takes():
    gpt5 = backend_config(None, ModelOverrides(model="gpt-5")).roles
    assert (gpt5["executive"].max_tokens, gpt5["executive"].timeout_s) == (8192, 120.0)
    assert gpt5["executive"].reasoning_effort == "high"  # the paper's xhigh: gpt-5 tops at high
    assert (gpt5["landmark_categories"].max_tokens, gpt5["grounder"].max_tokens) == (1024, 4096)
    assert gpt5["grounder"].reasoning_effort == "medium"
    assert (
        backend_config(None, ModelOverrides(model="gpt-5.5")).roles["executive"].reasoning_effort
        == "xhigh"
    )
    for chat_or_open in ("gpt-4o", "qwen2.5-vl-72b-instruct"):
        roles = backend_config(None, ModelOverrides(model=chat_or_open)).roles
        assert {r.reasoning_effort for r in roles.values()} == {None}
        assert roles["skill_policy"].max_tokens == 8192
    flags = ModelOverrides(model="gpt-5", max_tokens=500, reasoning_effort="low", timeout_s=9)
    roles = backend_config(None, flags).roles
    assert {(r.max_tokens, r.reasoning_effort, r.timeout_s) for r in roles.values()} == {
        (500, "low", 9)
    }
