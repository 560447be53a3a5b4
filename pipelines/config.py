"""Stage configuration: `conf/<stage>.yaml` overlaid by the active profile's overrides, checked
against the stage's typed schema (`StageConfig`); where stages write (`Outputs`); the one error
base the CLI reports as a one-line message (`EfmError`).

One setting lives in one place: the default is in `conf/<stage>.yaml`, or, for a setting several
stages share (the behaviour-cloning grid, the RoboGPT architecture), in a section of
`conf/shared.yaml` that each of those stages names (`StageConfig.SHARED`, and in dvc.yaml as a
param). A profile file (`conf/profiles/<name>.yaml`) holds only what that profile changes, keyed by
stage or shared section. The active profile is `conf/profile.yaml:profile` (so DVC tracks it as a
param), unless a caller names one. No stage reads another stage's conf file.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pydantic
import yaml


def project_root() -> Path:
    """The project folder: $EFM_ROOT, else the nearest folder at or above the working directory
    holding dvc.yaml and conf/ (DVC runs stage commands there), else this checkout."""
    if os.environ.get("EFM_ROOT"):
        return Path(os.environ["EFM_ROOT"]).resolve()
    here = Path.cwd().resolve()
    for d in (here, *here.parents):
        if (d / "dvc.yaml").exists() and (d / "conf").is_dir():
            return d
    return Path(__file__).resolve().parent.parent


REPO_ROOT = project_root()


def portable_path(path: str | Path) -> str:
    """`path` as written into outputs: relative to the project root where it lies inside it, relative to
    the Python environment's site-packages for installed package data, else as given. Outputs then hold
    the same bytes in any checkout folder (a fresh clone elsewhere matches the committed dvc.lock)."""
    import sysconfig

    p = Path(path).absolute()
    for base, label in ((REPO_ROOT, None), (Path(sysconfig.get_paths()["purelib"]), "site-packages")):
        try:
            rel = p.relative_to(base.absolute())
        except ValueError:
            continue
        return str(rel) if label is None else f"<{label}>/{rel}"
    return str(path)


CONF_DIR = REPO_ROOT / "conf"
PROFILES = ("default", "smoke", "paper")


class EfmError(Exception):
    """The base of every error caused by the user's input or data (a config, a dataset, a command
    line): `efm` prints it as one line and exits with status 2. Library code raises a subclass."""


class UserError(EfmError):
    """A command-line argument or request that cannot be carried out."""


class ConfigError(EfmError, ValueError):
    """A configuration file or override is invalid; the message names the file and key."""


def read_yaml(path: Path) -> dict[str, Any]:
    """Parse a YAML mapping, raising ConfigError naming the file (and line) when it is not one."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except FileNotFoundError as e:
        raise ConfigError(f"{path}: no such config file") from e
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: invalid YAML: {e}") from e
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at top level, got {type(data).__name__}")
    return data


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Return base with override applied recursively (mappings merge, everything else replaces)."""
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def active_profile(conf_dir: Path = CONF_DIR) -> str:
    """The profile named in conf/profile.yaml."""
    name = read_yaml(conf_dir / "profile.yaml").get("profile", "default")
    if name not in PROFILES:
        raise ConfigError(f"{conf_dir / 'profile.yaml'}: profile {name!r} is not one of {PROFILES}")
    return name


def load_stage_config(stage: str, profile: str | None = None, conf_dir: Path = CONF_DIR) -> dict[str, Any]:
    """The merged, untyped mapping of conf/<stage>.yaml under a profile (the active one when None):
    the layer `load_config` checks against a stage's schema. Stages never call it (each reads its
    own typed config, which the CLI loads).

    Unknown keys in a profile override are rejected, so a typo cannot silently do nothing.
    """
    profile = profile or active_profile(conf_dir)
    if profile not in PROFILES:
        raise ConfigError(f"profile {profile!r} is not one of {PROFILES}")
    cfg = _overlay(read_yaml(conf_dir / f"{stage}.yaml"), stage, profile, conf_dir)
    cfg["profile"] = profile
    return cfg


SHARED_FILE = "shared.yaml"


def _overlay(cfg: dict[str, Any], name: str, profile: str, conf_dir: Path) -> dict[str, Any]:
    """cfg with the profile's section `name` merged in; unknown keys are a ConfigError."""
    if profile == "default":
        return cfg
    path = conf_dir / "profiles" / f"{profile}.yaml"
    override = read_yaml(path).get(name, {}) or {}
    unknown = sorted(set(override) - set(cfg))
    if unknown:
        raise ConfigError(f"{path}: {name}: unknown keys {unknown} (known: {sorted(cfg)})")
    return deep_merge(cfg, override)


def load_shared(section: str, profile: str | None = None, conf_dir: Path = CONF_DIR) -> dict[str, Any]:
    """Section `section` of conf/shared.yaml under a profile (the active one when None)."""
    profile = profile or active_profile(conf_dir)
    path = conf_dir / SHARED_FILE
    shared = read_yaml(path)
    if section not in shared:
        raise ConfigError(f"{path}: no section {section!r} (sections: {sorted(shared)})")
    return _overlay(dict(shared[section]), section, profile, conf_dir)


class _Checked(pydantic.BaseModel):
    """Unknown keys and wrong types rejected, frozen, `replace` for checked copies: what every typed
    config and config section shares."""

    model_config = pydantic.ConfigDict(extra="forbid", frozen=True)

    def replace(self, **changes: Any) -> _Checked:
        """A checked copy with `changes` applied (a nested mapping given replaces the whole field)."""
        return type(self).model_validate({**self.model_dump(), **changes})


class StageConfig(_Checked):
    """The base of every stage's typed config: its fields are the keys of conf/<stage>.yaml (no
    defaults here: the values live in conf/), plus `profile`, and one field per shared section
    (`SHARED`: field name -> section of conf/shared.yaml). Unknown keys and wrong types are
    rejected when the config is loaded, naming the file and key."""

    SHARED: ClassVar[dict[str, str]] = {}
    profile: str = "default"


class ConfigSection(_Checked):
    """The base of a nested typed mapping of a config (a section of conf/shared.yaml, a model's
    settings): unknown keys and wrong types are rejected as in StageConfig."""


def _validation_message(e: pydantic.ValidationError, where: str) -> str:
    problems = "; ".join(
        f"{'.'.join(str(x) for x in err['loc']) or '<top>'}: {err['msg']}" for err in e.errors()
    )
    return f"{where}: {problems}"


def load_config[Config: StageConfig](
    schema: type[Config], stage: str, profile: str | None = None, conf_dir: Path = CONF_DIR
) -> Config:
    """The typed config of one stage under a profile (the active one when None): conf/<stage>.yaml
    with the profile's overrides, and the shared sections the schema names."""
    profile = profile or active_profile(conf_dir)
    raw = load_stage_config(stage, profile, conf_dir)
    for field, section in schema.SHARED.items():
        if field in raw:
            raise ConfigError(
                f"{conf_dir / f'{stage}.yaml'}: key {field!r} belongs in {SHARED_FILE} section {section!r}"
            )
        raw[field] = load_shared(section, profile, conf_dir)
    try:
        return schema.model_validate(raw)
    except pydantic.ValidationError as e:
        where = f"{conf_dir / f'{stage}.yaml'} (profile {profile})"
        raise ConfigError(_validation_message(e, where)) from None


def stage_output(name: str, conf_dir: Path = CONF_DIR, root: Path = REPO_ROOT) -> Path:
    """The output path of stage/dataset `name` as conf/paths.yaml declares it (as dvc.yaml does):
    its own entry, else <paths.datasets>/<name>."""
    paths = read_yaml(conf_dir / "paths.yaml").get("paths", {})
    if name in paths:
        return root / paths[name]
    if "datasets" not in paths:
        raise ConfigError(f"{conf_dir / 'paths.yaml'}: no path for {name!r} and no 'datasets' folder")
    return root / paths["datasets"] / name


@dataclass(frozen=True)
class Outputs:
    """Where one stage writes: `main` (its dataset, report folder or file, as dvc.yaml lists it) and
    `checkpoints` (its model checkpoints). `efm stage NAME --output DIR` redirects both: DIR and
    DIR/checkpoints."""

    main: Path
    checkpoints: Path

    @classmethod
    def default(cls, stage: str) -> Outputs:
        """The paths conf/paths.yaml (and so dvc.yaml) gives the stage."""
        return cls(stage_output(stage), stage_output("checkpoints") / stage)

    @classmethod
    def under(cls, output: str | Path) -> Outputs:
        """Everything under `output` (the --output of the CLI, a test's tmp folder)."""
        output = Path(output)
        return cls(output, output / "checkpoints")


def as_outputs(outputs: Outputs | str | Path) -> Outputs:
    """A stage's `outputs` argument: an Outputs, or one path to write everything under."""
    return outputs if isinstance(outputs, Outputs) else Outputs.under(outputs)
