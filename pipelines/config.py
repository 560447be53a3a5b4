"""Stage configuration: `conf/<stage>.yaml` overlaid by the active profile's overrides; where
stages write (`Outputs`); the one error base the CLI reports as a one-line message (`EfmError`).

One setting lives in one place: the default is in `conf/<stage>.yaml`; a profile file
(`conf/profiles/<name>.yaml`) holds only what that profile changes, keyed by stage. The active
profile is `conf/profile.yaml:profile` (so DVC tracks it as a param), unless a caller names one.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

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
    """The merged config of one stage under a profile (the active one when None).

    Unknown keys in a profile override are rejected, so a typo cannot silently do nothing.
    """
    profile = profile or active_profile(conf_dir)
    if profile not in PROFILES:
        raise ConfigError(f"profile {profile!r} is not one of {PROFILES}")
    cfg = read_yaml(conf_dir / f"{stage}.yaml")
    if profile != "default":
        path = conf_dir / "profiles" / f"{profile}.yaml"
        override = read_yaml(path).get(stage, {}) or {}
        unknown = sorted(set(override) - set(cfg))
        if unknown:
            raise ConfigError(f"{path}: {stage}: unknown keys {unknown} (known: {sorted(cfg)})")
        cfg = deep_merge(cfg, override)
    cfg["profile"] = profile
    return cfg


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
