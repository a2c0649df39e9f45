"""CLI conventions: help everywhere, one-line errors with exit code 2, profiles that name file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from hrc_cli.errors import ProfileError
from hrc_cli.io.profiles import load_profile


def test_root_help_lists_commands(hrc):
    res = hrc("--help")
    assert res.returncode == 0
    assert "collaborate" in res.stdout


def test_bad_option_value_is_one_line_exit_2(hrc):
    res = hrc("collaborate", "--intent", "telepathy")
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0
    assert "--intent" in res.stderr and "Traceback" not in res.stderr


def test_default_profile_loads_with_units():
    profile = load_profile()
    assert profile.section("robot").float("control_rate_hz", min=1) > 0


def test_profile_error_names_file_and_key(tmp_path: Path):
    bad = tmp_path / "bad.toml"
    bad.write_text('extends = "default"\n[safety]\nmax_force = "a lot"\n')
    profile = load_profile(bad)
    with pytest.raises(ProfileError) as err:
        profile.section("safety").float("max_force")
    assert str(bad) in str(err.value) and "[safety].max_force" in str(err.value)


def test_malformed_profile_is_profile_error(tmp_path: Path):
    bad = tmp_path / "broken.toml"
    bad.write_text("[robot\n")
    with pytest.raises(ProfileError, match="not valid TOML"):
        load_profile(bad)


def test_missing_profile_lists_shipped_ones():
    with pytest.raises(ProfileError, match=r"shipped profiles: .*default"):
        load_profile("no-such-profile")
