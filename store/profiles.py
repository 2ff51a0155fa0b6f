"""Robot profiles on disk: the built-in ones beside this module, or any YAML file a user writes."""

from __future__ import annotations

from pathlib import Path

import yaml

from alignav.models.errors import ProfileError
from alignav.models.profile import RobotProfile, profile_from_dict

BUILTIN_DIR = Path(__file__).parent / "profiles"


def builtin_profiles() -> dict[str, Path]:
    return {p.stem: p for p in sorted(BUILTIN_DIR.glob("*.yaml"))}


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """A profile from a built-in name (``husky-sim``) or a YAML file path."""
    builtins = builtin_profiles()
    path = builtins.get(str(name_or_path), Path(name_or_path))
    if not path.exists():
        raise ProfileError(f"no profile {str(name_or_path)!r}: not a built-in ({', '.join(builtins)}) nor an existing file")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as err:
        raise ProfileError(f"{path}: not a readable YAML profile ({err.__class__.__name__})") from None
    return profile_from_dict(data, default_name=path.stem)
